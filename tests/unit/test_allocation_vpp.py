"""Allocation over the eight signals (design.md §4.8): K·K⁻¹ with pitch-scaled reaction torques,
the split of each rotor's thrust between speed and pitch, attitude-first saturation, the
bumpless mode switch, and mode 0 unchanged."""

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from autopilot.control.actuator_model import ActuatorModel
from autopilot.control.allocation import AllocationLimits, Allocator, torque_scaled_K
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorState, Reference

AF = Airframe.from_yaml()
DT = 0.01
HOVER = np.array([0.0, 0.0, 0.0, 0.0, AF.mass * AF.gravity])
Z3 = np.zeros(3)


def alloc(mode, **kw):
    return Allocator(AF, AllocationLimits(mode=mode, **kw))


def settled_model(res):
    """An actuator model sitting at the allocation's actuators (a steady state)."""
    m = ActuatorModel(AF, DT)
    m.reset(ActuatorState(res.omega1, res.omega2, res.omega3, res.alpha1, res.alpha3, res.dbeta1, res.dbeta2,
                          res.dbeta3))
    return m


def test_mode_0_is_the_paper_allocation_with_nominal_pitch():
    a0, ref = alloc(0), Allocator(AF, AllocationLimits())
    v = np.array([0.1, 0.3, -0.05, 2.0, 50.0])
    r0, r = a0.allocate(v, ActuatorModel(AF, DT)), ref.allocate(v)
    assert r0.cmd == r.cmd and r0.cmd[5:] == (0.0, 0.0, 0.0)
    assert (r0.dbeta1, r0.dbeta2, r0.dbeta3) == (0, 0, 0)


def test_a_mode_that_does_not_exist_is_refused():
    with pytest.raises(ValueError, match="allocation mode"):
        alloc(3)


def test_torque_scaled_K_is_K_at_unit_ratios_and_scales_only_the_reaction_torques():
    assert np.array_equal(torque_scaled_K(AF.K, 1.0, 1.0), AF.K)
    Kh = torque_scaled_K(AF.K, 2.0, 0.5)
    diff = Kh != AF.K
    assert diff.sum() == 4 and Kh[0, 1] == 2 * AF.K[0, 1] and Kh[2, 2] == 0.5 * AF.K[2, 2]
    assert np.array_equal(Kh[3:], AF.K[3:])  # the forces X, Z do not see the torque


@pytest.mark.parametrize("mode", [1, 2])
def test_K_Kinv_the_settled_actuators_make_the_demand(mode):
    """Allocate, let the actuator model settle there, allocate again at its pitch (the reaction
    torques at that pitch): the actuators then make exactly the demand (K·K⁻¹ over 8 inputs)."""
    rng = np.random.default_rng(3)
    a = alloc(mode)
    for _ in range(30):
        v = np.array([*rng.normal(0, 0.3, 3), rng.normal(0, 3), rng.uniform(35, 65)])
        res = a.allocate(v)
        for _ in range(20):  # the fixed point of the pitch-dependent reaction torques
            res = a.allocate(v, settled_model(res))
        assert not res.saturated
        m = settled_model(res)
        assert np.allclose(m.v, v, rtol=1e-6, atol=1e-6), (m.v, v)


def test_split_mode_1_governed_speed_and_pitch_makes_each_rotors_thrust():
    a = alloc(1)
    res = a.allocate(HOVER)
    assert res.omega1 == res.omega3 == 0.75 * AF.omega_main_max
    assert res.omega2 == 0.4 * AF.omega_tail_max
    bm = AF.blade_main
    om1 = math.hypot(res.U[0], res.U[1])
    assert bm.ratios(res.dbeta1)[0] * res.omega1**2 == pytest.approx(om1, rel=1e-9)
    assert res.dbeta1 < 0  # the governed speed is above the hover speed: less pitch than beta0
    assert res.cmd[5] == pytest.approx(res.dbeta1 / bm.dbeta_scale)


def test_split_mode_2_speed_keeps_the_blade_at_its_nominal_pitch_and_pitch_carries_the_lag():
    a = alloc(2)
    res = a.allocate(HOVER)
    om1 = math.hypot(res.U[0], res.U[1])
    assert res.omega1 == pytest.approx(math.sqrt(om1)) and abs(res.dbeta1) < 1e-12  # at steady state: beta0
    assert res.omega2 == 0.2 * AF.omega_tail_max  # the tail keeps turning one way
    # a slow motor 20 % below its target: the pitch rises so that the thrust is there now
    m = settled_model(res)
    m.reset(dataclasses.replace(m.state, omega1=0.8 * res.omega1, omega3=0.8 * res.omega3))
    lag = a.allocate(HOVER, m)
    w_pred = lag.omega1 + (m.speeds[0] - lag.omega1) * m.motor_decay
    assert lag.dbeta1 > 0.01
    assert AF.blade_main.ratios(lag.dbeta1)[0] * w_pred**2 == pytest.approx(math.hypot(lag.U[0], lag.U[1]),
                                                                            rel=1e-9)


@pytest.mark.parametrize("mode", [1, 2])
def test_saturation_stays_attitude_first(mode):
    a = alloc(mode)
    v = np.array([0.3, -0.2, 0.1, 3.0, 52.0]) * np.array([1, 1, 1, 1, 3])  # Z three times the weight
    res = a.allocate(v)
    assert res.saturated and a.feasible(res.U)
    err = np.abs(res.achieved - v)
    assert np.max(err[:3]) < 0.05 * np.max(err[3:])
    assert all(-1 - 1e-12 <= c <= 1 + 1e-12 for c in res.cmd[3:])


def test_actuator_model_at_nominal_pitch_is_the_paper_model_and_off_it_scales_thrust():
    m = ActuatorModel(AF, DT)
    m.reset(ActuatorState(4800.0, 3000.0, 4700.0, 0.1, -0.1))
    v0, U0 = m.v.copy(), m.U.copy()
    m.reset(ActuatorState(4800.0, 3000.0, 4700.0, 0.1, -0.1, 0.05, -0.02, 0.0))
    g1, g2 = AF.blade_main.ratios(0.05)[0], AF.blade_tail.ratios(-0.02)[0]
    assert m.U == pytest.approx(U0 * np.array([g1, g1, 1, 1, g2]), rel=1e-12)
    assert m.v[4] != v0[4]
    # the pitch servo: a held command is followed at its time constant, within the range
    m.reset(ActuatorState(4800.0, 3000.0, 4700.0, 0.0, 0.0))
    m.step(4800.0, 3000.0, 4700.0, 0.0, 0.0, 0.01, 0.0, 0.0)
    assert m.dbeta[0] == pytest.approx(0.01 * (1 - math.exp(-DT / AF.pitch_tau)), rel=1e-9)


@pytest.fixture(scope="module")
def hovering():
    """The flight core and the plant hovering at the trim, 5 m up, for 3 s in mode 0."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from core_sim import core_at_hover

    core, plant = core_at_hover()
    ref = Reference(pos_W=np.array([0.0, 0.0, 5.0]), vel_W=Z3, acc_W=Z3)
    frame = plant.frame()
    for _ in range(300):
        frame = plant.step(core.step(frame, ref, armed=True).cmd)
    return core, plant, frame, ref


def test_mode_switch_in_flight_is_bumpless_on_the_plant(hovering):
    """NI_ALLOC_MODE changed in flight (the parameter store, as PARAM_SET does) 0 → 1 → 2 → 0:
    the position stays within 15 mm of the hover point (the first 3 s of mode 0: 5.5 mm), the
    controller stays ok, and the plant's rotors and blades move to each mode's split."""
    core, plant, frame, ref = hovering
    seen = {}
    for mode in (1, 2, 0, 2, 1, 0):
        core.params.set("NI_ALLOC_MODE", mode)
        worst = 0.0
        for _ in range(200):
            frame = plant.step(core.step(frame, ref, armed=True).cmd)
            worst = max(worst, float(np.max(np.abs(plant.truth.pos_W - ref.pos_W))))
        assert worst < 0.015 and core.controller_ok, (mode, worst)
        seen[mode] = plant.actuator_state
    assert seen[1].omega1 == pytest.approx(0.75 * AF.omega_main_max, rel=1e-3) and seen[1].dbeta1 < -0.003
    assert abs(seen[2].dbeta1) < 1e-3 and seen[2].omega2 > 0  # mode 2 settles at the nominal pitch
    assert max(abs(seen[0].dbeta1), abs(seen[0].dbeta2), abs(seen[0].dbeta3)) < 1e-12  # back at β0


def test_a_mode_number_that_does_not_exist_is_refused_by_the_store_and_changes_nothing():
    from autopilot.params.store import ParamStore

    store = ParamStore.load(values_path=None, persist=False)
    for bad in (3, -1, 1.5):
        with pytest.raises(ValueError):
            store.set("NI_ALLOC_MODE", bad)
        assert store["NI_ALLOC_MODE"] == 0


def test_the_small_solver_matches_numpy():
    from autopilot.control.allocation import _solve_small

    rng = np.random.default_rng(8)
    for _ in range(50):
        K = torque_scaled_K(AF.K, *rng.uniform(0.3, 3.0, 2))
        v = rng.normal(size=5)
        assert np.allclose(_solve_small(K, v), np.linalg.solve(K, v), rtol=1e-10, atol=1e-12)
