"""Position INDI for x and z (paper §4.2.1, Eq. 22-27; design.md §4.3)."""

import math

import numpy as np
import pytest

from autopilot.control.position_indi import PositionGains, PositionIndi

GAINS = PositionGains(kp_x=3.1, ki_x=0.1, kd_x=2.7, kp_z=5.3, ki_z=1.0, kd_z=2.9, i_limit=2.0, g_damp=0.005)
M = 5.0


def _G(phi, th, psi):
    return np.array([[math.cos(th) * math.cos(psi),
                      math.sin(phi) * math.sin(psi) + math.cos(phi) * math.sin(th) * math.cos(psi)],
                     [-math.sin(th), math.cos(phi) * math.cos(th)]]) / M


def test_pid_with_feed_forward_is_the_parallel_form():
    pos = PositionIndi(M, GAINS, 0.01)
    ax, az = pos.accel_des(0.0, 1.0, 0.5, 0.0, 1.0, 1.5, 1.0, 0.2, 0.3, -0.1, integrate=True)
    assert ax == pytest.approx(0.3 + 2.7 * 0.5 + 3.1 * 1.0 + 0.1 * 1.0 * 0.01)
    assert az == pytest.approx(-0.1 + 2.9 * 0.2 + 5.3 * 0.5 + 1.0 * 0.5 * 0.01)


def test_integrators_are_clamped_and_stop_when_saturated():
    pos = PositionIndi(M, GAINS, 0.01)
    for _ in range(10000):
        pos.accel_des(0.0, 0.0, 0, 0, 5.0, 5.0, 0, 0, 0, 0, integrate=True)
    assert pos.i_x == pytest.approx(2.0) and pos.i_z == pytest.approx(2.0)
    pos.reset()
    pos.accel_des(0.0, 0.0, 0, 0, 5.0, 5.0, 0, 0, 0, 0, integrate=False)
    assert pos.i_x == 0.0 and pos.i_z == 0.0


def test_increment_inverts_G_away_from_the_singularity():
    pos = PositionIndi(M, GAINS, 0.01)
    rng = np.random.default_rng(4)
    for _ in range(20):
        phi, th, psi = rng.uniform(-0.5, 0.5), rng.uniform(-0.8, 0.8), rng.uniform(-1.0, 1.0)
        da = rng.normal(0, 2, 2)
        u = pos.forces(da + 1.0, (1.0, 1.0), (3.0, 49.0), phi, th, psi)
        du = np.array(u) - (3.0, 49.0)
        assert np.allclose(_G(phi, th, psi) @ du, da, rtol=1e-3, atol=1e-4)
        assert pos.g_matrix(phi, th, psi) == pytest.approx(tuple(_G(phi, th, psi).ravel()))


def test_increment_stays_bounded_at_the_singularity():
    pos = PositionIndi(M, GAINS, 0.01)
    u = pos.forces((1.0, 0.0), (0.0, 0.0), (0.0, 49.0), 0.0, 0.0, math.pi / 2)
    assert all(math.isfinite(v) for v in u)
    assert max(abs(u[0]), abs(u[1] - 49.0)) < 1.0 / (2 * GAINS.g_damp / M**2) + 1.0


def test_closed_loop_point_mass_tracks_a_step_in_x_and_z():
    """ẍ, z̈ = G û − g e_z with û applied exactly: INDI with perfect û_0 and measured acceleration."""
    dt, g = 0.01, 9.81
    pos = PositionIndi(M, GAINS, dt)
    x = np.zeros(2)
    v = np.zeros(2)
    u = np.array([0.0, M * g])
    acc = np.zeros(2)
    for _ in range(3000):
        ad = pos.accel_des(x[0], x[1], v[0], v[1], 1.0, 0.5, 0, 0, 0, 0, integrate=True)
        u = np.array(pos.forces(ad, acc, u, 0.0, 0.1, 0.3))
        acc = _G(0.0, 0.1, 0.3) @ u - (0.0, g)
        v = v + acc * dt
        x = x + v * dt
    # x: the Table 2 PID has a slow integrator mode (pole near −K_I/K_P = −0.03 rad/s)
    assert x[0] == pytest.approx(1.0, abs=0.03)
    assert x[1] == pytest.approx(0.5, abs=2e-3)
