"""Control allocation (paper Eq. 9-10; design.md §4.1, §6.1): round trips, limits, attitude first."""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control.allocation import AllocationLimits, Allocator, actuators_from_U, trim_actuator_state
from autopilot.model.airframe import Airframe


@pytest.fixture(scope="module")
def af():
    return Airframe.from_yaml()


@pytest.fixture(scope="module")
def alloc(af):
    return Allocator(af, AllocationLimits())


def _hover(af):
    return np.array([0.0, 0.0, 0.0, 0.0, af.mass * af.gravity])


def test_U_to_actuators_to_U_round_trip(af):
    rng = np.random.default_rng(1)
    for _ in range(50):
        w1, w3 = rng.uniform(1000, 7000, 2)
        a1, a3 = rng.uniform(-1.5, 1.5, 2)
        w2 = rng.uniform(-30000, 30000)
        U = af.U_from_actuators(w1, w2 * abs(w2), w3, a1, a3)
        back = actuators_from_U(U)
        assert np.allclose(back, (w1, a1, w3, a3, w2), rtol=1e-9)


def test_demand_to_channels_to_demand_round_trip_when_unsaturated(af, alloc):
    v = np.array([0.3, -0.2, 0.1, 3.0, 52.0])
    res = alloc.allocate(v)
    assert not res.saturated
    U = alloc.U_from_cmd(res.cmd)
    assert np.allclose(af.K @ U, v, rtol=1e-9, atol=1e-9)
    assert np.allclose(res.achieved, v)


def test_channels_follow_the_simlink_map(af, alloc):
    res = alloc.allocate(np.array([0.1, 0.3, -0.05, 2.0, 50.0]))
    w1, s, w3, a1, a3, b1, b2, b3 = res.cmd
    assert (b1, b2, b3) == (0.0, 0.0, 0.0)  # mode 0: the nominal pitch
    assert w1 == pytest.approx(res.omega1 / af.omega_main_max)
    assert w3 == pytest.approx(res.omega3 / af.omega_main_max)
    assert a1 == pytest.approx(res.alpha1 / af.tilt_max) and a3 == pytest.approx(res.alpha3 / af.tilt_max)
    # T2 = k_T2 s|s| w2max² equals k_T2 u5
    assert af.k_T_tail * s * abs(s) * af.omega_tail_max**2 == pytest.approx(af.k_T_tail * res.U[4])


def test_hover_trim_is_unsaturated_and_symmetric(af, alloc):
    res = alloc.allocate(_hover(af))
    assert not res.saturated
    assert res.omega1 == pytest.approx(res.omega3)
    assert 4700 < res.omega1 < 4900
    st = trim_actuator_state(af, _hover(af))
    assert st.omega1 == pytest.approx(res.omega1)


def test_thrust_saturation_keeps_the_attitude_moments(af, alloc):
    v = np.array([0.4, -0.3, 0.2, 0.0, 200.0])  # Z far beyond the ~103 N the rotors can make
    res = alloc.allocate(v)
    assert res.saturated
    assert alloc.feasible(res.U)
    assert np.allclose(res.achieved[:3], v[:3], atol=0.02)      # attitude kept
    assert res.achieved[4] < 110.0                               # thrust gave way
    assert max(res.omega1, res.omega3) == pytest.approx(af.omega_main_max, rel=1e-6)


def test_attitude_error_is_far_smaller_than_force_error_when_saturated(af, alloc):
    v = np.array([2.0, 1.5, 0.8, 30.0, 95.0])
    res = alloc.allocate(v)
    assert res.saturated and alloc.feasible(res.U)
    err = np.abs(res.achieved - v)
    assert np.max(err[:3]) < 0.05 * np.max(err[3:])


def test_every_allocation_is_within_the_limits(af, alloc):
    rng = np.random.default_rng(2)
    for _ in range(100):
        v = np.array([*rng.normal(0, 2, 3), rng.normal(0, 40), rng.uniform(-20, 150)])
        res = alloc.allocate(v)
        assert alloc.feasible(res.U), v
        assert 0 <= res.cmd[0] <= 1 + 1e-12 and 0 <= res.cmd[2] <= 1 + 1e-12
        assert -1 - 1e-12 <= res.cmd[1] <= 1 + 1e-12
        assert abs(res.cmd[3]) <= 1 + 1e-12 and abs(res.cmd[4]) <= 1 + 1e-12
        assert res.U[0] > 0 and res.U[2] > 0


def test_non_reversible_tail_never_pushes_negative(af):
    alloc = Allocator(af, AllocationLimits(tail_reversible=False))
    v = np.array([0.0, -0.5, 0.0, 0.0, 49.0])  # nose-up (M < 0) moment wants negative tail thrust
    res = alloc.allocate(v)
    assert res.saturated
    assert res.U[4] >= 0 and res.cmd[1] >= 0


def test_tilt_limit_is_respected(af):
    af30 = dataclasses.replace(af, tilt_max=math.radians(30.0))
    alloc = Allocator(af30, AllocationLimits())
    res = alloc.allocate(np.array([0.0, 0.0, 0.0, 45.0, 49.0]))  # wants ~43 deg of tilt
    assert res.saturated and alloc.feasible(res.U)
    assert abs(res.alpha1) <= math.radians(30.0) + 1e-9 and abs(res.alpha3) <= math.radians(30.0) + 1e-9
    assert abs(res.cmd[3]) <= 1 + 1e-12


def test_active_set_solver_matches_scipy_bvls():
    from scipy.optimize import lsq_linear

    from autopilot.control.allocation import bvls_active_set

    rng = np.random.default_rng(5)
    for _ in range(200):
        A = rng.normal(size=(5, 5)) * rng.uniform(0.1, 100, size=(5, 1))
        b = rng.normal(size=5) * 10
        lb = -rng.uniform(0.1, 1, 5)
        ub = rng.uniform(0.1, 1, 5)
        ref = lsq_linear(A, b, bounds=(lb, ub), method="bvls").x
        x0 = np.clip(np.linalg.solve(A, b), lb, ub)
        x = bvls_active_set(A.T @ A, A.T @ b, lb, ub, x0)
        cost = np.sum((A @ x - b) ** 2)
        cost_ref = np.sum((A @ ref - b) ** 2)
        assert np.all(x >= lb - 1e-12) and np.all(x <= ub + 1e-12)
        assert cost <= cost_ref * (1 + 1e-7) + 1e-9


def test_both_solvers_allocate_alike(af):
    fast = Allocator(af, AllocationLimits())
    ref = Allocator(af, AllocationLimits(), solver="scipy")
    rng = np.random.default_rng(6)
    for _ in range(50):
        v = np.array([*rng.normal(0, 2, 3), rng.normal(0, 40), rng.uniform(-20, 150)])
        a, b = fast.allocate(v), ref.allocate(v)
        assert a.saturated == b.saturated
        assert np.allclose(a.achieved[:3], b.achieved[:3], atol=1e-3)
        assert np.allclose(a.achieved[3:], b.achieved[3:], atol=0.05)
