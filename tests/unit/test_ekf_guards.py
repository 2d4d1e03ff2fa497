"""No exception escapes the EKF, and its divergence tests reflect reality (design.md §5.2).

A singular or non-finite innovation covariance skips the update (counted, ``singular``); any
exception inside the filter is caught, counted and latched as divergence ("numerical fault");
repeated resets are divergence ("reset rate"), not health.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.estimation import models as M
from autopilot.estimation.ekf import EkfConfig, Navig8EKF
from autopilot.estimation.health import UNUSABLE_REASONS
from autopilot.model.datatypes import BaroSample, ImuSample, MagSample, PositionFix
from autopilot.model.frames import w_from_ned

G = 9.81
MAG_W = w_from_ned([0.21, 0.0, 0.43])
Q0 = np.array([1.0, 0.0, 0.0, 0.0])

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


def at_rest(ekf: Navig8EKF, steps: int, k0: int = 1, fix=lambda k: np.zeros(3)) -> int:
    """Feed ``steps`` 100 Hz steps at rest (mag every step, the fix ``fix(k)`` every 2nd)."""
    for k in range(k0, k0 + steps):
        t = k * 10_000
        ekf.predict(ImuSample(t, np.zeros(3), np.array([0.0, 0.0, G])))
        ekf.update_mag(MagSample(t, MAG_W.copy()))
        if k % 2 == 0:
            ekf.update_position(PositionFix(t, fix(k), np.full(3, 1e-4)))
    return k0 + steps


def new_ekf(**changes) -> Navig8EKF:
    ekf = Navig8EKF(EkfConfig.defaults(MAG_W, G).replace(**changes))
    ekf.initialise(0, np.zeros(3), np.zeros(3), Q0)
    return ekf


@settings(max_examples=200, deadline=None)
@given(st.lists(floats, min_size=9, max_size=9), st.lists(floats, min_size=3, max_size=3))
def test_a_3x3_update_never_raises_and_skips_a_singular_or_non_finite_innovation_covariance(s, y):
    """(The 1/det of the adjugate inverse once raised ZeroDivisionError out of a flight.)"""
    S = np.array(s).reshape(3, 3)
    xn = np.zeros(M.N_NOM)
    xn[M.I_Q] = 1.0
    P = np.zeros((M.N_ERR, M.N_ERR))
    H = np.zeros((3, M.N_ERR))
    out = np.zeros(2)
    xn0 = xn.copy()
    M._fuse(xn, P, H, np.array(y), S, 1e300, out)           # P = 0: S is R itself
    if not np.all(np.isfinite(S)):
        assert out[1] == -1.0 and np.isnan(out[0])
    if out[1] == -1.0:
        np.testing.assert_array_equal(xn, xn0)              # skipped: nothing changed
    assert out[1] in (-1.0, 0.0, 1.0)


def test_a_zero_or_negative_determinant_is_skipped():
    for S in (np.zeros((3, 3)), -np.eye(3), np.ones((3, 3)), np.diag([1.0, 1.0, 0.0])):
        xn = np.zeros(M.N_NOM)
        xn[M.I_Q] = 1.0
        out = np.zeros(2)
        M._fuse(xn, np.zeros((M.N_ERR, M.N_ERR)), np.zeros((3, M.N_ERR)), np.ones(3), S, 1e300, out)
        assert out[1] == -1.0, S


@settings(max_examples=100, deadline=None)
@given(floats, floats)
def test_a_scalar_update_never_raises(s, y):
    xn = np.zeros(M.N_NOM)
    xn[M.I_Q] = 1.0
    out = np.zeros(2)
    P, H = np.zeros((M.N_ERR, M.N_ERR)), np.zeros((1, M.N_ERR))
    M._fuse(xn, P, H, np.array([y]), np.array([[s]]), 9.0, out)
    if not s > 0.0 or not np.isfinite(s):
        assert out[1] == -1.0


def test_a_zero_innovation_covariance_is_skipped_and_counted_not_raised():
    ekf = new_ekf(baro_mode=2, baro_noise=1e-4)
    at_rest(ekf, 20)
    ekf.kf.P[:] = 0.0                                        # S = R only ...
    ekf._baro_r = 0.0                                        # ... and R = 0: S = 0
    ekf._pbb = 0.0
    xn = ekf._xn.copy()
    ekf._fuse_baro(BaroSample(ekf._t_d, 0.0, 1013.25), 0.0)  # at the delayed epoch
    h = ekf.health()
    assert h.baro.singular == 1 and h.baro.rejected == 0 and h.faults == 0
    assert ekf.status().singular == 1
    np.testing.assert_array_equal(ekf._xn, xn)


def test_an_exception_inside_the_filter_is_caught_counted_and_latched_as_divergence(monkeypatch):
    ekf = new_ekf()
    k = at_rest(ekf, 50)
    assert not ekf.health().diverged

    def boom(*_a):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(M, "fuse_fix", boom)
    k = at_rest(ekf, 4, k0=k)                                # two fixes: both raise inside
    monkeypatch.undo()
    k = at_rest(ekf, 50, k0=k)                               # healthy inputs again
    h = ekf.health()
    assert h.faults == 2 and h.fault.startswith("ZeroDivisionError")
    assert h.diverged and h.diverged_reason == "numerical fault" in UNUSABLE_REASONS
    assert ekf.status().faults == 2 and ekf.status().diverged
    ekf.initialise(k * 10_000, np.zeros(3), np.zeros(3), Q0)   # a re-initialised filter is clean
    assert not ekf.health().diverged


def test_an_exception_in_the_prediction_is_caught(monkeypatch):
    ekf = new_ekf()
    k = at_rest(ekf, 10)
    monkeypatch.setattr(M, "predict_kernel", lambda *_a: 1 / 0)
    at_rest(ekf, 5, k0=k)
    assert ekf.health().faults >= 1 and ekf.health().diverged


def test_repeated_resets_to_the_fix_are_divergence_not_health():
    """A fix that keeps jumping by 0.5 m every 1.5 s: each jump is rejected, then reset to
    (EKF_FIX_TOUT); one reset is recovery, EKF_DIV_RESETS of them within EKF_DIV_RST_T is not.
    Re-anchoring off (EKF_EVP_JMP = 0): with it each of these steps is a move of the fix's frame
    (the next test)."""
    ekf = new_ekf(fix_jump_sd=0.0)
    k = at_rest(ekf, 200)
    flags = []
    for j in range(1, 5):
        off = np.array([0.5 * (j % 2), 0.0, 0.0])
        k = at_rest(ekf, 150, k0=k, fix=lambda _k, off=off: off.copy())
        flags.append((ekf.health().resets, ekf.flags().reason))
    assert [r for r, _ in flags] == [1, 2, 3, 4]
    assert flags[0][1] == "" and flags[1][1] == ""         # one, two resets: recovered
    assert flags[2][1] == "reset rate" == flags[3][1]      # three within 10 s: diverged
    at_rest(ekf, 1000, k0=k)                                # at the origin, 10 s without a reset
    assert ekf.health().resets == 4 and ekf.flags().reason == ""


def test_a_fix_that_steps_while_the_vehicle_is_at_rest_is_re_anchored_each_time_not_reset_to():
    # design.md §5.3: the IMU says at rest, the noiseless fix steps 0.5 m and stays: each step is
    # learnt as a move of the fix's frame, reported, and the state stays where the vehicle is
    ekf = new_ekf()
    k = at_rest(ekf, 200)
    for j in range(1, 5):
        off = np.array([0.5 * (j % 2), 0.0, 0.0])
        k = at_rest(ekf, 150, k0=k, fix=lambda _k, off=off: off.copy())
        assert ekf.flags().reason == "" and not ekf.health().starved
    h = ekf.health()
    assert h.resets == 0 and len(ekf.fix_reanchors()) == 4
    assert "vio" not in [u for u, _, _ in ekf.sensor_faults()]     # the repeats at rest: not stuck
    assert np.allclose(ekf.fix_offset(), 0.0, atol=1e-6) and np.max(np.abs(ekf.nav().pos_W)) < 1e-3


def test_reset_rate_test_off_with_EKF_DIV_RESETS_0():
    ekf = new_ekf(div_resets=0, fix_jump_sd=0.0)
    k = at_rest(ekf, 200)
    for j in range(1, 5):
        off = np.array([0.5 * (j % 2), 0.0, 0.0])
        k = at_rest(ekf, 150, k0=k, fix=lambda _k, off=off: off.copy())
    assert ekf.health().resets == 4 and not ekf.health().diverged
