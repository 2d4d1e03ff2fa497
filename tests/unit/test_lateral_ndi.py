"""Lateral NDI/INDI with the reference model (paper §4.2.2; design.md §4.4, §4.7)."""

import math

import numpy as np
import pytest

from autopilot.control.lateral_ndi import LAW_INDI, LAW_NDI, LateralGains, LateralNdi
from autopilot.control.sigma_pi import NetworkParams, SigmaPiNetwork

M, G = 5.0, 9.81


PHI_MAX = math.radians(45)


def _lat(law=LAW_NDI, rm_omega=0.0, nn=False, phi_max=PHI_MAX):
    gains = LateralGains(k_p=0.9, k_d=1.4, law=law, rm_omega=rm_omega, rm_zeta=1.0, phi_max=phi_max)
    return LateralNdi(M, gains, SigmaPiNetwork(NetworkParams(enabled=nn), 0.9, 1.4), 0.01)


def test_ndi_inverts_the_lateral_model():
    lat = _lat()
    X, Z, eul = 2.0, 50.0, (0.05, 0.2, 0.4)
    out = lat.update(0.1, -0.2, 0.3, 0.1, 0.05, eul, X, 0.0, Z, (0, 0.3, 0), (0, 0.1, 0), 0.0, 0.0)
    v = 0.05 + 0.9 * 0.2 + 1.4 * 0.3
    assert out.v == pytest.approx(v)
    phi, th, psi = eul
    f = (X * math.cos(th) * math.sin(psi) + Z * math.cos(phi) * math.sin(th) * math.sin(psi)) / M
    g = -Z * math.cos(psi) / M
    assert f + g * math.sin(out.phi_d) == pytest.approx(v)


def test_positive_y_demand_rolls_negative_in_hover():
    # body y is left: +φ tilts the thrust toward −y, so moving +y needs φ_d < 0
    out = _lat().update(0.0, 0.0, 1.0, 0.0, 0.0, (0, 0, 0), 0.0, 0.0, M * G, (0, 1, 0), (0, 0, 0), 0.0, 0.0)
    assert out.phi_d < 0


def test_roll_command_is_limited():
    out = _lat().update(0.0, 0.0, 100.0, 0.0, 0.0, (0, 0, 0), 0.0, 0.0, M * G, (0, 100, 0), (0, 0, 0), 0, 0)
    assert out.phi_d == pytest.approx(-math.radians(45))


def test_indi_law_is_an_increment_on_the_filtered_roll():
    lat = _lat(law=LAW_INDI)
    sf, ayf = math.sin(0.1), -0.5
    out = lat.update(0.0, 0.0, 0.2, 0.0, 0.0, (0.1, 0, 0), 0.0, 0.0, M * G, (0, 0.2, 0), (0, 0, 0), sf, ayf)
    g = -M * G / M
    assert out.u_y == pytest.approx(sf + (out.v - ayf) / g)


def test_reference_model_is_a_smooth_second_order_step():
    lat = _lat(rm_omega=2.0)
    lat.reset(0.0, 0.0)
    ys = []
    for _ in range(500):
        lat.update(0.0, 0.0, 1.0, 0.0, 0.0, (0, 0, 0), 0.0, 0.0, M * G, (0, 1, 0), (0, 0, 0), 0, 0)
        ys.append(lat.y_rm)
    ys = np.array(ys)
    assert ys[-1] == pytest.approx(1.0, abs=1e-3)
    assert np.all(np.diff(ys) >= -1e-12) and ys.max() <= 1.0 + 1e-9  # ζ = 1: no overshoot
    # matches the critically damped step 1 − (1 + ωt) e^{−ωt}
    t = 0.01 * np.arange(1, 501)
    assert np.allclose(ys, 1 - (1 + 2 * t) * np.exp(-2 * t), atol=1e-9)


def test_pass_through_follows_the_reference_exactly():
    lat = _lat(rm_omega=0.0)
    lat.update(0.0, 0.0, 0.7, 0.2, -0.1, (0, 0, 0), 0.0, 0.0, M * G, (0, 0.7, 0), (0, 0, 0), 0, 0)
    assert (lat.y_rm, lat.vy_rm, lat.ay_rm) == (0.7, 0.2, -0.1)


def test_modelled_side_force_is_cancelled_by_the_ndi():
    # a +Y side force in level hover pushes +y; with it in f, the law leans against it (φ_d > 0)
    Y = 0.02
    with_y = _lat().update(0.0, 0.0, 0.0, 0.0, 0.0, (0, 0, 0), 0.0, Y, M * G, (0, 0, 0), (0, 0, 0), 0, 0)
    assert M * G * -math.sin(with_y.phi_d) / M + Y / M == pytest.approx(0.0, abs=1e-12)
    gains = LateralGains(k_p=0.9, k_d=1.4, use_side_force=False)
    paper = LateralNdi(M, gains, SigmaPiNetwork(NetworkParams(enabled=False), 0.9, 1.4), 0.01)
    out = paper.update(0.0, 0.0, 0.0, 0.0, 0.0, (0, 0, 0), 0.0, Y, M * G, (0, 0, 0), (0, 0, 0), 0, 0)
    assert out.phi_d == 0.0
