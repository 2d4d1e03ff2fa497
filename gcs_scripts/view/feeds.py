"""Sources of a viewed flight (design.md §7.5): the in-process loop, MAVLink telemetry, a ULog.

Each turns what it has into :class:`gcs_scripts.view.scene.ViewSample` s and events for a
:class:`gcs_scripts.view.stream.FlightView` (or anything with ``sample``, ``event`` and ``due``):

* :class:`InProcessFeed`: the observer of :func:`gcs_scripts.flight.inprocess.fly_in_process`:
  the plant's truth and actuator state (every channel of its ``ActuatorState``), the reference;
* :class:`TelemetryFeed`: a :attr:`gcs_scripts.client.vehicle.Vehicle.listeners` callback on the
  ground-station link: the pose from HIL_STATE_QUATERNION when the truth is forwarded, else the
  vehicle's estimate (LOCAL_POSITION_NED, ATTITUDE_QUATERNION); the desired position and yaw from
  POSITION_TARGET_LOCAL_NED, roll and pitch from ATTITUDE_TARGET; rotor speeds from ESC_STATUS,
  tilts (and any further channel) from the normalised commands of ACTUATOR_OUTPUT_STATUS; mode and
  arming changes from HEARTBEAT, STATUSTEXT (failsafes among them) as text;
* :func:`replay_ulog`: a flight log the autopilot wrote (design.md §6.4): the estimate, the
  setpoints, the actuator commands scaled to physical units, the vehicle status and the logged
  texts.

MAVLink and the ULog are NED/FRD; everything is converted to the paper's frames here
(:mod:`autopilot.model.frames`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from autopilot.mavlink.actuator_telemetry import MAVLink_esc_status_message
from autopilot.model import frames
from autopilot.model.airframe import Airframe
from autopilot.model.geo import Home
from gcs_scripts.client.px4_modes import mode_name
from gcs_scripts.view.scene import ViewSample

__all__ = ["InProcessFeed", "TelemetryFeed", "replay_ulog", "physical_from_commands", "COMMAND_CHANNELS"]

#: The normalised command channels in HIL_ACTUATOR_CONTROLS order, with their physical names.
COMMAND_CHANNELS = ("omega1", "omega2", "omega3", "alpha1", "alpha3")
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
_ESC = MAVLink_esc_status_message.unpacker
_SEVERITY = {0: "CRITICAL", 1: "CRITICAL", 2: "CRITICAL", 3: "ERROR", 4: "WARN", 5: "INFO", 6: "INFO",
             7: "DEBUG"}


def physical_from_commands(cmds, af: Airframe) -> dict[str, float]:
    """Channel name -> physical value of normalised commands (w1, tail, w3, a1, a3, ...):
    rotor speeds w * omega_max [rad/s], tilts a * tilt_max [rad] (the plant's mapping, design.md
    §6.1); channels beyond the five keep their normalised value as ``cmd<N>``."""
    scale = (af.omega_main_max, af.omega_tail_max, af.omega_main_max, af.tilt_max, af.tilt_max)
    out = {}
    for i, v in enumerate(cmds):
        if i < len(COMMAND_CHANNELS):
            out[COMMAND_CHANNELS[i]] = float(v) * scale[i]
        else:
            out[f"cmd{i + 1}"] = float(v)
    return out


class InProcessFeed:
    """The in-process loop's observer (:func:`gcs_scripts.flight.inprocess.fly_in_process`): the
    truth, the reference and every field of the plant's actuator state."""

    def __init__(self, view):
        self.view = view
        self._names: tuple[str, ...] | None = None

    def due(self, t_s: float) -> bool:
        return self.view.due(t_s)

    def step(self, t_s: float, truth, ref, phi_d: float, act) -> None:
        if self._names is None:
            self._names = tuple(f.name for f in dataclasses.fields(act))
        self.view.sample(ViewSample(
            t_s=t_s, pos_W=truth.pos_W, q_WB=truth.q_WB, pos_d_W=ref.pos_W,
            euler_d=(phi_d, ref.theta, ref.psi),
            actuators={n: getattr(act, n) for n in self._names}))

    def event(self, t_s: float, text: str) -> None:
        self.view.event(t_s, text)


class TelemetryFeed:
    """A Vehicle listener that shows the vehicle from its MAVLink telemetry (module docstring).

    Never raises on a message: a value it cannot use is ignored."""

    def __init__(self, view, airframe: Airframe | None = None):
        self.view = view
        self.af = airframe or Airframe.from_yaml()
        self.home: Home | None = None
        self.t_s = 0.0
        self.truth_seen = False
        self.q_WB: np.ndarray | None = None
        self.pos_d_W: np.ndarray | None = None
        self.euler_d = [math.nan, math.nan, math.nan]
        self.actuators: dict[str, float] = {}
        self._mode: tuple[bool, int] | None = None
        self._esc_seen = False

    def __call__(self, msg) -> None:
        try:
            self._on(msg)
        except (AttributeError, TypeError, ValueError, IndexError, OverflowError):
            pass

    def _on(self, msg) -> None:
        kind = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            self.t_s = msg.time_boot_ms * 1e-3
        if kind == "ATTITUDE_QUATERNION":
            self.q_WB = frames.quat_w_from_ned(np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float))
        elif kind == "ATTITUDE" and self.q_WB is None:
            self.q_WB = frames.quat_from_euler(*frames.euler_w_from_ned(msg.roll, msg.pitch, msg.yaw))
        elif kind == "LOCAL_POSITION_NED" and not self.truth_seen and self.q_WB is not None:
            self._sample(self.t_s, np.array([msg.x, -msg.y, -msg.z]), self.q_WB)
        elif kind == "HOME_POSITION" and self.home is None:
            self.home = Home(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        elif kind == "HIL_STATE_QUATERNION" and self.home is not None:
            self.truth_seen = True
            n, e, d = self.home.to_local(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
            q = frames.quat_w_from_ned(np.asarray(msg.attitude_quaternion, dtype=float))
            self._sample(msg.time_usec * 1e-6, np.array([n, -e, -d]), q)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self.pos_d_W = np.array([msg.x, -msg.y, -msg.z])
            self.euler_d[2] = -msg.yaw
        elif kind == "ATTITUDE_TARGET":
            phi, theta, _ = frames.euler_from_quat(frames.quat_w_from_ned(np.asarray(msg.q, dtype=float)))
            self.euler_d[0], self.euler_d[1] = phi, theta
        elif kind in ("ESC_STATUS", "UNKNOWN_291"):
            # pymavlink's common dialect lacks ESC_STATUS (id 291): decoded here from its payload
            if kind == "UNKNOWN_291":
                frame = bytes(msg.data)  # the whole frame: header (10 bytes in MAVLink 2), payload, CRC
                head = 10 if frame[0] == 0xFD else 6
                raw = frame[head:head + frame[1]].ljust(_ESC.size, b"\0")[:_ESC.size]
                vals = _ESC.unpack(raw)
                index, rpm = vals[-1], vals[1:5]
            else:
                index, rpm = msg.index, msg.rpm
            if index == 0:
                self._esc_seen = True
                for i, name in enumerate(("omega1", "omega2", "omega3")):
                    self.actuators[name] = float(rpm[i]) * RPM_TO_RAD_S
        elif kind == "ACTUATOR_OUTPUT_STATUS" and msg.active >= 5:
            # the tilts (and any further channel) as commanded; the rotor speeds too until the
            # ESCs report them
            for name, v in physical_from_commands(msg.actuator[:msg.active], self.af).items():
                if not (self._esc_seen and name.startswith("omega")):
                    self.actuators[name] = v
        elif kind == "HEARTBEAT" and msg.autopilot != 8:  # MAV_AUTOPILOT_INVALID: not a vehicle
            st = (bool(msg.base_mode & 128), int(msg.custom_mode))
            if st != self._mode:
                if self._mode is None or st[0] != self._mode[0]:
                    self.view.event(self.t_s, "armed" if st[0] else "disarmed")
                if self._mode is None or st[1] != self._mode[1]:
                    self.view.event(self.t_s, f"mode {mode_name(st[1])}")
                self._mode = st
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
            self.view.event(self.t_s, text.rstrip("\x00"), _SEVERITY.get(int(msg.severity), "INFO"))

    def _sample(self, t_s: float, pos_W: np.ndarray, q_WB: np.ndarray) -> None:
        self.view.sample(ViewSample(t_s=t_s, pos_W=pos_W, q_WB=q_WB, pos_d_W=self.pos_d_W,
                                    euler_d=tuple(self.euler_d), actuators=dict(self.actuators)))


def _series(log, name: str):
    for d in log.data_list:
        if d.name == name and len(d.data["timestamp"]):
            return d.data
    return None


def _hold(t_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the latest source sample at or before each time (-1: none yet)."""
    return np.searchsorted(t_src, t, side="right") - 1


def replay_ulog(path: Path, view, airframe: Airframe | None = None) -> tuple[float, float]:
    """Log the flight of a ULog the autopilot wrote into ``view``; returns its (first, last)
    simulation time [s]. Raises ValueError if the file holds no estimate to show."""
    from pyulog import ULog

    af = airframe or Airframe.from_yaml()
    log = ULog(str(path))
    lpos, att = _series(log, "vehicle_local_position"), _series(log, "vehicle_attitude")
    if lpos is None or att is None:
        raise ValueError(f"{path}: no vehicle_local_position/vehicle_attitude in this log")
    t = lpos["timestamp"].astype(float) * 1e-6
    pos = np.column_stack([lpos["x"], -lpos["y"], -lpos["z"]]).astype(float)
    t_att = att["timestamp"].astype(float) * 1e-6
    q_ned = np.column_stack([att[f"q[{i}]"] for i in range(4)]).astype(float)
    i_att = _hold(t_att, t)
    sp = _series(log, "trajectory_setpoint")
    asp = _series(log, "vehicle_attitude_setpoint")
    act = _series(log, "actuator_outputs")
    i_sp = _hold(sp["timestamp"].astype(float) * 1e-6, t) if sp is not None else None
    i_asp = _hold(asp["timestamp"].astype(float) * 1e-6, t) if asp is not None else None
    i_act = _hold(act["timestamp"].astype(float) * 1e-6, t) if act is not None else None
    n_out = 0 if act is None else sum(1 for k in act if k.startswith("output["))
    events = []
    st = _series(log, "vehicle_status")
    if st is not None:
        prev = None
        for k in range(len(st["timestamp"])):
            cur = (int(st["arming_state"][k]) == 2, int(st["custom_mode"][k]), bool(st["failsafe"][k]))
            ts = float(st["timestamp"][k]) * 1e-6
            if prev is None or cur[0] != prev[0]:
                events.append((ts, "armed" if cur[0] else "disarmed"))
            if prev is None or cur[1] != prev[1]:
                events.append((ts, f"mode {mode_name(cur[1])}"))
            if cur[2] and (prev is None or not prev[2]):
                events.append((ts, "failsafe active"))
            prev = cur
    events += [(m.timestamp * 1e-6, m.message) for m in log.logged_messages]
    events.sort(key=lambda e: e[0])
    ev = 0
    for k in range(len(t)):
        while ev < len(events) and events[ev][0] <= t[k]:
            view.event(*events[ev])
            ev += 1
        if i_att[k] < 0 or not view.due(t[k]):
            continue
        q = frames.quat_w_from_ned(q_ned[i_att[k]])
        pos_d, eul_d = None, [math.nan, math.nan, math.nan]
        if i_sp is not None and i_sp[k] >= 0:
            j = i_sp[k]
            pos_d = np.array([sp["position[0]"][j], -sp["position[1]"][j], -sp["position[2]"][j]],
                             dtype=float)
            eul_d[1], eul_d[2] = -float(sp["pitch"][j]), -float(sp["yaw"][j])
        if i_asp is not None and i_asp[k] >= 0:
            eul_d[0] = float(asp["roll_body"][i_asp[k]])
        acts = {}
        if i_act is not None and i_act[k] >= 0:
            j = i_act[k]
            n = min(int(act["noutputs"][j]), n_out)
            acts = physical_from_commands([act[f"output[{i}]"][j] for i in range(n)], af)
        view.sample(ViewSample(t_s=float(t[k]), pos_W=pos[k], q_WB=q, pos_d_W=pos_d, euler_d=tuple(eul_d),
                               actuators=acts))
    for e in events[ev:]:
        view.event(*e)
    return float(t[0]), float(t[-1])
