"""Test helper: a Vehicle flying a point mass that tracks its reference perfectly.

Not a test module. ``PerfectPlant`` makes the NavState the vehicle would see if the controller
tracked the reference exactly (position and velocity = reference), and drops to the ground when
the reference is None, so the state machine's logic can be tested in isolation.
"""

from __future__ import annotations

import numpy as np

from autopilot.commander.status import VehicleOutput
from autopilot.commander.vehicle import Vehicle
from autopilot.model.datatypes import NavState, Reference
from autopilot.model.frames import quat_from_euler
from autopilot.model.geo import Home
from autopilot.params.store import ParamStore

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
        self.controller_ok = True
        self.estimate_usable = True
        self.actuator_ok = True
        self.actuator_terminal = False
        self.outputs: list[VehicleOutput] = []

    def nav(self) -> NavState:
        return nav_at(self.t, self.pos, self.vel, self.psi)

    def step(self) -> VehicleOutput:
        out = self.v.step(self.t, self.nav(), self.estimator_ok, self.sim_ok, self.controller_ok,
                          self.estimate_usable, self.actuator_ok, self.actuator_terminal)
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


# --- MAVLink service stack -------------------------------------------------------------------
from pymavlink.dialects.v20 import development as dev  # noqa: E402

from autopilot.mavlink.commands import CommandService  # noqa: E402
from autopilot.mavlink.heartbeat import HeartbeatService  # noqa: E402
from autopilot.mavlink.messages import MessageRegistry  # noqa: E402
from autopilot.mavlink.offboard import OffboardService  # noqa: E402
from autopilot.mavlink.service import Outbox  # noqa: E402
from autopilot.mavlink.telemetry import TelemetryService  # noqa: E402

SYSID = 1
GCS = ("127.0.0.1", 14550)


def wire(msg, src=(255, 190)):
    """Pack ``msg`` with a MAVLink 2 encoder as ``src`` and decode it back (as received)."""
    enc = dev.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    buf = msg.pack(enc)
    return dev.MAVLink(None).decode(bytearray(buf))


class Stack:
    """Vehicle + services wired as the shell would, with a PerfectPlant stepping them."""

    def __init__(self, mission=None, **overrides):
        self.v, self.plant = ready_vehicle(mission=mission, **overrides)
        self.params = self.v.params
        self.outbox = Outbox()
        self.registry = MessageRegistry(self.outbox)
        self.heartbeat = HeartbeatService(self.outbox, self.registry, self.v, self.params, SYSID)
        self.commands = CommandService(self.outbox, self.registry, self.v, HOME, SYSID)
        self.offboard = OffboardService(self.outbox, self.v, self.params, SYSID)
        self.telemetry = TelemetryService(self.outbox, self.registry, self.params, HOME)
        self.services = [self.heartbeat, self.offboard, self.commands, self.telemetry, self.registry]

    def send(self, msg, peer=GCS, src=(255, 190)) -> bool:
        m = wire(msg, src)
        return any(s.handle(m, peer, self.plant.t) for s in self.services)

    def step(self, snapshot_fn=None):
        from autopilot.mavlink.telemetry import TelemetrySnapshot
        out = self.plant.step()
        snap = snapshot_fn(out) if snapshot_fn else TelemetrySnapshot(out.time_us, self.v.nav, out)
        self.telemetry.update(snap)
        for s in self.services:
            s.tick(out.time_us)
        return out

    def run(self, seconds: float, snapshot_fn=None):
        for _ in range(int(round(seconds * 1e6 / DT_US))):
            self.step(snapshot_fn)

    def drain(self):
        return [m for _, m in self.outbox.drain()]

    def command(self, cmd, *params, src=(255, 190)):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(dev.MAVLink_command_long_message(SYSID, 1, cmd, 0, *p), src=src)
        acks = [m for m in self.drain_keep() if m.get_type() == "COMMAND_ACK" and m.command == cmd]
        assert len(acks) == 1, acks
        return acks[0].result

    def drain_keep(self):
        """Drain the outbox; remember the messages in ``self.last`` too."""
        self.last = self.drain()
        return self.last
