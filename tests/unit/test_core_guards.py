"""No exception escapes the flight core's control step; a bad command is never sent (design.md §5.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core import FlightCore
from autopilot.model import frames
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import Reference
from autopilot.model.sim_config import load_sim_config
from autopilot.params.store import ParamStore
from sitl.plant import Plant


@pytest.fixture(scope="module")
def hovering():
    """A core aligned and flying at the hover trim for 1.5 s (EKF feedback), and its plant."""
    af = Airframe.from_yaml()
    sim = load_sim_config()
    plant = Plant.from_sim(af, sim, "none", 2)
    trim = plant.hover_trim()
    plant.reset(plant.hover_trim_state((0.0, 0.0, 5.0)))
    mag_W = frames.w_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float))
    core = FlightCore(af, ParamStore.load(persist=False), mag_W, 0.01)
    core.reset(trim.command, trim.actuators)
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
