"""Airframe constants and the effectiveness K (paper Table 3, Eq. 3-8; design.md §3.1, §4.1)."""

import dataclasses

import numpy as np
import pytest

from autopilot.model.airframe import Airframe, ConfigError


@pytest.fixture(scope="module")
def af():
    return Airframe.from_yaml()


def test_rotor_constants_match_design(af):
    assert af.k_T_main == pytest.approx(1.0628e-6, rel=1e-4)
    assert af.k_T_tail == pytest.approx(1.1765e-8, rel=1e-4)
    assert af.k_To_main == pytest.approx(1.2222e-7, rel=1e-4)
    assert af.k_To_tail == pytest.approx(5.765e-10, rel=1e-3)


def test_hover_speed_is_about_4800_rad_s(af):
    w = np.sqrt(af.mass * af.gravity / (2 * af.k_T_main * np.cos(af.dihedral)))
    assert 4700 < w < 4900


def test_K_times_K_inverse_is_identity(af):
    assert np.allclose(af.K @ af.K_inv, np.eye(5), atol=1e-9)
    assert np.allclose(af.K_inv @ af.K, np.eye(5), atol=1e-9)


def test_K_condition_number_about_225(af):
    assert 150 < np.linalg.cond(af.K) < 300


def test_inertia_uses_standard_minus_Ixz_sign(af):
    assert af.inertia[0, 2] == pytest.approx(0.0147)
    assert np.allclose(af.inertia @ af.inertia_inv, np.eye(3))


def test_K_matches_explicit_moments_at_zero_dihedral(af):
    """With γ = 0 the controller model equals p × F + reaction torque for every rotor."""
    af0 = dataclasses.replace(af, dihedral=0.0)
    rng = np.random.default_rng(1)
    for _ in range(20):
        w1, w3 = rng.uniform(1000, 7000, 2)
        a1, a3 = rng.uniform(-1.5, 1.5, 2)
        w2sq = rng.uniform(-1e8, 1e8)
        n1, n2, n3 = af0.rotor_axes(a1, a3)
        F1 = af0.k_T_main * w1**2 * n1
        F3 = af0.k_T_main * w3**2 * n3
        F2 = af0.k_T_tail * w2sq * n2
        tau = (np.cross(af0.p1, F1) + af0.k_To_main * w1**2 * n1
               + np.cross(af0.p3, F3) - af0.k_To_main * w3**2 * n3
               + np.cross(af0.p2, F2) + af0.k_To_tail * w2sq * n2)
        F = F1 + F2 + F3
        U = af0.U_from_actuators(w1, w2sq, w3, a1, a3)
        assert np.allclose(af0.K @ U, [tau[0], tau[1], tau[2], F[0], F[2]], rtol=1e-9, atol=1e-9)


def test_missing_entry_is_a_config_error(tmp_path):
    bad = tmp_path / "af.yaml"
    bad.write_text("mass: {value: 5, unit: kg}\n")
    with pytest.raises(ConfigError, match="missing airframe entry"):
        Airframe.from_yaml(bad)


def test_malformed_yaml_is_a_config_error(tmp_path):
    bad = tmp_path / "af.yaml"
    bad.write_text("mass: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        Airframe.from_yaml(bad)
