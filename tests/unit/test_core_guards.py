"""No exception escapes the flight core's control step; a bad command is never sent (design.md §5.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core_sim import core_at_hover
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core import FlightCore
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import Reference
from autopilot.params.store import ParamStore


@pytest.fixture(scope="module")
def hovering():
    """A core aligned and flying at the hover trim for 1.5 s (EKF feedback), and its plant."""
    core, plant = core_at_hover()
    z3 = np.zeros(3)
    ref = Reference(pos_W=np.array([0.0, 0.0, 5.0]), vel_W=z3, acc_W=z3)
    frame = plant.frame()
    for _ in range(150):
        out = core.step(frame, ref, armed=True)
        frame = plant.step(out.cmd)
    assert core.aligned and core.estimator_ok and core.controller_ok
    return core, plant, frame, ref


def fly(core, plant, frame, ref, n):
    outs = []
    for _ in range(n):
        out = core.step(frame, ref, armed=True)
        outs.append(out)
        frame = plant.step(out.cmd)
    return frame, outs


def test_an_exception_in_the_controller_holds_the_last_good_command_and_is_counted(hovering, monkeypatch):
    core, plant, frame, ref = hovering
    frame, outs = fly(core, plant, frame, ref, 3)
    good = outs[-1].cmd

    def boom(*_a):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(core.controller, "update", boom)
    frame, outs = fly(core, plant, frame, ref, 5)
    assert core.control_faults == 5 and core.control_held == 5
    assert core.control_fault.startswith("ZeroDivisionError")
    assert not core.controller_ok and not core.estimate_usable
    assert core.failure_reason.startswith("controller: command held")
    for o in outs:
        assert (o.cmd.w1, o.cmd.tail, o.cmd.w3, o.cmd.a1, o.cmd.a3) == (good.w1, good.tail, good.w3, good.a1,
                                                                       good.a3)
        assert o.cmd.armed and o.control is None
    monkeypatch.undo()
    frame, outs = fly(core, plant, frame, ref, 3)
    assert core.controller_ok and core.estimate_usable and core.control_held == 5


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(0, 4))
def test_a_non_finite_command_is_never_sent(hovering, bad, channel):
    core, plant, frame, ref = hovering
    real = core.controller.update

    def corrupt(*a):
        out = real(*a)
        cmd = list(out.cmd)
        cmd[channel] = bad
        return out.__class__(**{**{f: getattr(out, f) for f in out.__dataclass_fields__}, "cmd": tuple(cmd)})

    core.controller.update = corrupt
    try:
        out = core.step(plant.frame(), ref, armed=True)
    finally:
        del core.controller.update
    c = out.cmd
    assert all(math.isfinite(v) for v in (c.w1, c.tail, c.w3, c.a1, c.a3))
    assert not core.controller_ok
    core.step(plant.frame(), ref, armed=True)
    assert core.controller_ok


def test_a_non_finite_estimate_is_an_estimator_failure_and_unusable(hovering):
    """(Last: it leaves the fixture's filter corrupted.)"""
    core, plant, frame, ref = hovering
    saved = core.ekf._xn.copy()
    core.ekf._xn[0] = math.nan
    try:
        core.step(plant.frame(), ref, armed=True)
        assert not core.estimator_ok and not core.estimate_usable
        assert core.failure_reason in ("non-finite estimate", "non-finite state or covariance")
    finally:
        core.ekf._xn[:] = saved


# --- the failure detector (FD_FAIL_*) -----------------------------------------------------------

def _detector():
    af = Airframe.from_yaml()
    core = FlightCore(af, ParamStore.load(persist=False), np.array([0.21, 0.0, -0.43]), 0.01)
    return core


def _feed(core, phi, phi_d, pos=(0.0, 0.0, 5.0), vel=(0.0, 0.0, 0.0)):
    from types import SimpleNamespace as NS
    nav = NS(euler=(phi, 0.0, 0.0), pos_W=np.array(pos), vel_W=np.array(vel))
    ctrl = NS(phi_d=phi_d, theta_d=0.0)
    ref = NS(pos_W=np.array([0.0, 0.0, 5.0]), vel_W=np.zeros(3))
    core.tracking = core._failure_detector(nav, ctrl, ref)
    return core.tracking


def test_the_failure_detector_ignores_the_transient_of_a_roll_command_reversal():
    core = _detector()
    bound = math.radians(core.params["FD_FAIL_R"])
    beyond = 0
    for k in range(100):                              # -45° to +45°, the roll lagging by 0.1 s
        phi = 0.785 - 1.57 * math.exp(-k * 0.01 / 0.1)
        beyond += abs(phi - 0.785) > bound
        assert _feed(core, phi, 0.785) == "", k
    assert beyond >= 9                                # beyond the bound for 0.09 s, < FD_FAIL_T


def test_the_failure_detector_trips_on_a_growing_roll_oscillation_and_says_so():
    core = _detector()
    t_max = core.params["FD_FAIL_T"]
    trip = None
    for k in range(400):                              # 1.4 Hz, amplitude growing 0.1 -> 1.1 rad
        t = k * 0.01
        phi = (0.1 + 0.25 * t) * math.sin(2 * math.pi * 1.4 * t)
        if _feed(core, phi, 0.0) and trip is None:
            trip = t
    assert trip is not None and core.tracking == "roll error" and not core.controller_ok
    first_beyond = (math.radians(core.params["FD_FAIL_R"]) - 0.1) / 0.25   # amplitude reaches the bound
    assert first_beyond < trip < first_beyond + 1.0 + t_max


def test_the_failure_detector_trips_on_a_growing_position_error_but_not_a_shrinking_one():
    core = _detector()
    for k in range(200):                              # flying toward a setpoint 10 m away at 3 m/s
        x = -10.0 + 0.03 * k
        assert _feed(core, 0.0, 0.0, pos=(x, 0.0, 5.0), vel=(3.0, 0.0, 0.0)) == ""
    core = _detector()
    trips = [_feed(core, 0.0, 0.0, pos=(0.05 * k, 0.0, 5.0), vel=(5.0, 0.0, 0.0)) for k in range(100)]
    first = trips.index("position error")
    assert 0.05 * first < 2.0 + 5.0 * (core.params["FD_FAIL_T"] + 0.02)      # 2 m, then FD_FAIL_T


@pytest.mark.parametrize("name", ["FD_FAIL_R", "FD_FAIL_POS"])
def test_a_zero_bound_turns_its_test_off(name):
    core = _detector()
    core.params.set(name, 0.0)
    core._fd = core._fd_limits()
    for k in range(100):
        if name == "FD_FAIL_R":
            assert _feed(core, 1.5, 0.0) == ""
        else:
            assert _feed(core, 0.0, 0.0, pos=(0.1 * k, 0.0, 5.0), vel=(10.0, 0.0, 0.0)) == ""
