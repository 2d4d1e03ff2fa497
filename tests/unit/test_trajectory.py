"""Reference trajectories (design.md §7): analytic derivatives against finite differences."""

import math

import numpy as np
import pytest

from autopilot.navigation.trajectory import CASES, make_trajectory, min_jerk

ORIGIN = np.array([1.0, -2.0, 5.0])


def _fd_check(traj, h=1e-4):
    ts = np.linspace(0.01, traj.duration_s - 0.01, 97)
    for t in ts:
        r, rp, rm = traj.reference(t), traj.reference(t + h), traj.reference(t - h)
        assert np.allclose((rp.pos_W - rm.pos_W) / (2 * h), r.vel_W, atol=1e-6), t
        assert np.allclose((rp.vel_W - rm.vel_W) / (2 * h), r.acc_W, atol=1e-5), t
        assert (rp.theta - rm.theta) / (2 * h) == pytest.approx(r.theta_dot, abs=1e-6)
        assert (rp.theta_dot - rm.theta_dot) / (2 * h) == pytest.approx(r.theta_ddot, abs=1e-5)
        assert (rp.psi - rm.psi) / (2 * h) == pytest.approx(r.psi_dot, abs=1e-6)
        assert (rp.psi_dot - rm.psi_dot) / (2 * h) == pytest.approx(r.psi_ddot, abs=1e-5)


@pytest.mark.parametrize("name", CASES)
def test_each_trajectory_derivatives_match_finite_differences(name):
    _fd_check(make_trajectory(name, ORIGIN))


def test_paper_path_is_eq43_about_the_origin():
    tr = make_trajectory("paper", ORIGIN)
    assert tr.duration_s == 150.0
    t = 37.0
    r = tr.reference(t)
    s1, c1 = math.sin(0.1 * t), math.cos(0.1 * t)
    assert np.allclose(r.pos_W - ORIGIN, (10 * s1, 2 * c1 + 2, s1))
    assert r.theta == pytest.approx(0.3 * math.sin(0.1 * t)) and r.psi == pytest.approx(math.sin(0.05 * t))
    assert np.allclose(tr.reference(0.0).pos_W, ORIGIN + (0, 4, 0))


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(-1.0, 0.0, 2.0) == (0.0, 0.0, 0.0)
    assert min_jerk(5.0, 0.0, 2.0) == (1.0, 0.0, 0.0)
    s, sd, sdd = min_jerk(1.0, 0.0, 2.0)
    assert s == pytest.approx(0.5) and sdd == pytest.approx(0.0, abs=1e-12)


def test_sidestep_moves_sideways_and_holds():
    tr = make_trajectory("sidestep", ORIGIN, distance_m=3.0)
    end = tr.reference(tr.duration_s)
    assert np.allclose(end.pos_W, ORIGIN + (0, 3, 0)) and not np.any(end.vel_W)


def test_pitch_hover_target_is_capped_to_the_tilt_envelope():
    tr = make_trajectory("pitch-hover", ORIGIN, theta_target_rad=1.6, tilt_max_rad=math.radians(60),
                         tilt_margin_rad=math.radians(5))
    assert tr.reference(tr.duration_s).theta == pytest.approx(math.radians(55))
    assert np.allclose(tr.reference(5.0).pos_W, ORIGIN)
    ok = make_trajectory("pitch-hover", ORIGIN, theta_target_rad=-0.8)
    assert ok.reference(ok.duration_s).theta == pytest.approx(-0.8)


def test_climb_descent_returns_to_the_start():
    tr = make_trajectory("climb-descent", ORIGIN, distance_m=2.0)
    zs = [tr.reference(t).pos_W[2] for t in np.linspace(0, tr.duration_s, 200)]
    assert max(zs) == pytest.approx(ORIGIN[2] + 2.0)
    assert tr.reference(tr.duration_s).pos_W[2] == pytest.approx(ORIGIN[2])


def test_unknown_case_is_refused():
    with pytest.raises(ValueError):
        make_trajectory("loop", ORIGIN)
