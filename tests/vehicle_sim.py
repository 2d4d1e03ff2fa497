"""Test helper: a Vehicle flying a point mass that tracks its reference perfectly.

Not a test module. ``PerfectPlant`` makes the NavState the vehicle would see if the controller
tracked the reference exactly (position and velocity = reference), and drops to the ground when
the reference is None, so the state machine's logic can be tested in isolation.
"""

from __future__ import annotations

import numpy as np

from autopilot.datatypes import NavState, Reference
from autopilot.frames import quat_from_euler
from autopilot.geo import Home
from autopilot.params import ParamStore
from autopilot.vehicle import Vehicle, VehicleOutput

HOME = Home(51.0784, -114.1340, 1111.0)
DT_US = 10_000


def params(**overrides) -> ParamStore:
    store = ParamStore.load(values_path=None, persist=False)
    for k, v in overrides.items():
        store.set(k, v)
    return store


def nav_at(t_us: int, pos, vel=(0.0, 0.0, 0.0), psi: float = 0.0, theta: float = 0.0) -> NavState:
    z3 = np.zeros(3)
    return NavState(time_us=t_us, pos_W=np.array(pos, float), vel_W=np.array(vel, float),
                    q_WB=quat_from_euler(0.0, theta, psi), euler=(0.0, theta, psi), omega_B=z3,
                    accel_W=z3, gyro_bias=z3, accel_bias=z3)


class PerfectPlant:
    """Feeds a Vehicle at 100 Hz with nav = its reference (or resting on the ground)."""

    def __init__(self, vehicle: Vehicle, pos=(0.0, 0.0, 0.0), t_us: int = 0):
        self.v = vehicle
        self.t = t_us
        self.pos = np.array(pos, float)
        self.vel = np.zeros(3)
        self.psi = 0.0
        self.estimator_ok = True
        self.sim_ok = True
        self.outputs: list[VehicleOutput] = []

    def nav(self) -> NavState:
        return nav_at(self.t, self.pos, self.vel, self.psi)

    def step(self) -> VehicleOutput:
        out = self.v.step(self.t, self.nav(), self.estimator_ok, self.sim_ok)
        self.outputs.append(out)
        ref: Reference | None = out.ref
        if ref is not None:
            self.pos, self.vel, self.psi = np.array(ref.pos_W), np.array(ref.vel_W), ref.psi
        else:
            self.pos = np.array([self.pos[0], self.pos[1], 0.0])
            self.vel = np.zeros(3)
        self.t += DT_US
        return out

    def run(self, seconds: float) -> VehicleOutput:
        out = None
        for _ in range(int(round(seconds * 1e6 / DT_US))):
            out = self.step()
        return out

    def run_until(self, cond, timeout_s: float) -> VehicleOutput:
        for _ in range(int(round(timeout_s * 1e6 / DT_US))):
            out = self.step()
            if cond(out):
                return out
        raise AssertionError(f"condition not met in {timeout_s} s; last {self.outputs[-1]}")


def ready_vehicle(mission=None, **overrides) -> tuple[Vehicle, PerfectPlant]:
    """A vehicle on the ground at home with a converged estimator, stepped for 1 s."""
    v = Vehicle(params(**overrides), HOME, mission)
    plant = PerfectPlant(v)
    plant.run(1.0)
    return v, plant
