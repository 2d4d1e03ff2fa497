"""After landing and disarm the EKF estimate is within 5 cm of the truth (design.md §3.6, §5).

The plant delivers each IMU sample as a real IMU does after its anti-alias filter: the mean
specific force and rate over the sample interval (sitl/dynamics.py). Sampled at the end of the
10 ms step instead, the touchdown spike aliased in and the estimate ended 0.4-0.85 m off on the
ground. This flies the real plant, flight core and commander in one loop (no sockets): take off
to 2 m, hover, land, auto-disarm.
"""

from __future__ import annotations

import numpy as np

from autopilot.commander.modes import FlightMode
from autopilot.commander.vehicle import Vehicle
from autopilot.core import FlightCore
from autopilot.model import frames
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorCommand, ActuatorState
from autopilot.model.geo import Home
from autopilot.model.sim_config import load_sim_config
from autopilot.params.store import ParamStore
from sitl.plant import Plant

HOME = Home(51.0784, -114.1340, 1111.0)


def test_the_estimate_is_within_5_cm_of_the_truth_after_landing_and_disarm():
    af = Airframe.from_yaml()
    sim = load_sim_config()
    plant = Plant.from_sim(af, sim, "none", 1)
    plant.reset(plant.resting_state())
    params = ParamStore.load(persist=False)
    mag_W = frames.w_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float))
    core = FlightCore(af, params, mag_W, 0.01)
    core.reset(ActuatorCommand(0, 0.0, 0.0, 0.0, 0.0, 0.0, False), ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0))
    v = Vehicle(params, HOME)
    frame = plant.frame()
    phase, t_phase, disarmed_at = "wait", 0, None
    for _ in range(3000):                                   # at most 30 s of vehicle time
        now = frame.time_us
        nav = core.estimate(frame)
        out = v.step(now, nav, core.estimator_ok, True, core.controller_ok, core.estimate_usable)
        if phase == "wait" and core.estimator_ok and now > 2_000_000:
            assert v.arm(now) == 0 and v.takeoff(2.0) == 0
            phase, t_phase = "up", now
        elif phase == "up" and v.mode is FlightMode.LOITER and now - t_phase > 6_000_000:
            assert v.land() == 0
            phase = "land"
        elif phase == "land" and not v.armed:
            disarmed_at = now
            phase = "down"
        elif phase == "down" and now - disarmed_at > 1_000_000:
            break
        cmd = core.control(frame, nav, out.ref, out.armed).cmd
        frame = plant.step(cmd)
    assert phase == "down", phase
    est, truth = core.ekf.nav().pos_W, frame.truth.pos_W
    err = float(np.linalg.norm(est - truth))
    assert err < 0.05, (err, est, truth)
    h = core.health()
    assert not h.diverged and h.resets == 0
