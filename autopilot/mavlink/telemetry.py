"""Telemetry streams (design.md §6.2; docs/mavlink.md "Telemetry").

The shell fills one :class:`TelemetrySnapshot` per vehicle step and hands it to
:meth:`TelemetryService.update`; the streams below are registered with the
:class:`~autopilot.mavlink.messages.MessageRegistry` at their SR_* default rates (vehicle time),
changeable with MAV_CMD_SET_MESSAGE_INTERVAL and requestable once with MAV_CMD_REQUEST_MESSAGE.
Vehicle events go out as STATUSTEXT from :meth:`TelemetryService.tick`.

Frames: the snapshot is in the paper frames (W z-up, B forward-left-up); every message is
NED/FRD, converted with :mod:`autopilot.model.frames` (x_NED = x_W, y_NED = −y_W, z_NED = −z_W;
roll = φ, pitch = −θ, yaw = −ψ; body rates FRD = (p, −q, −r)_B). Global positions are about
the configured :class:`~autopilot.model.geo.Home` (the W origin); ``time_boot_ms`` is the vehicle
clock (HIL_SENSOR time).

=========================  ================  ===============================================
message                    rate parameter    content
=========================  ================  ===============================================
SYS_STATUS                 SR_SYS_STATUS     sensor present/enabled/healthy bits, PREARM_CHECK, GEOFENCE
                                             (sensors and AHRS unhealthy while the simulator link
                                             is lost: sent by the shell at 1 Hz wall then)
ATTITUDE                   SR_ATTITUDE       roll/pitch/yaw NED, body rates FRD
ATTITUDE_QUATERNION        SR_ATT_QUAT       q NED<-FRD (w, x, y, z)
LOCAL_POSITION_NED         SR_LOCAL_POS      position and velocity about home
GLOBAL_POSITION_INT        SR_GLOBAL_POS     lat/lon/alt AMSL, relative alt, velocity, heading
HOME_POSITION              SR_HOME_POS       the home point (local origin)
EXTENDED_SYS_STATE         SR_EXT_STATE      landed state; VTOL state undefined (multirotor)
POSITION_TARGET_LOCAL_NED  SR_POS_TARGET     the reference being tracked
SERVO_OUTPUT_RAW,          SR_ACTUATORS      the eight actuator commands (ch 1-5 rotors and tilts,
ACTUATOR_OUTPUT_STATUS                       6-8 blade pitches): rotors 1000 + 1000 w, signed
                                             channels 1500 + 500 s [µs]; raw normalised values
ESTIMATOR_STATUS           SR_EST_STATUS     solution flags, test ratios, accuracies
ESC_STATUS                 SR_ACTUATORS      the rotor speeds the plant's ESCs report (rpm, tail signed)
NAMED_VALUE_FLOAT          SR_NAMED_VALUE    controller internals: v_ad, indi_dL..indi_dZ, sat, act_meas
HIL_STATE_QUATERNION       SR_TRUTH          the plant's ground truth, forwarded (off by default;
                                             for scoring scripts: never used for control)
=========================  ================  ===============================================

Every message packs whatever the snapshot holds (design.md §6.3): integer fields are clamped to
their range (:mod:`autopilot.mavlink.wire_ints`), NaN becomes the field's "unknown" value where the
message defines one (GLOBAL_POSITION_INT.hdg UINT16_MAX) and 0 where it does not; float fields
carry NaN as it is; the packer's net (:func:`autopilot.mavlink.fastpack.packable`) covers the rest.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.commander.status import VehicleOutput
from autopilot.mavlink import actuator_telemetry
from autopilot.mavlink.actuator_telemetry import MAVLINK_MSG_ID_ESC_STATUS
from autopilot.mavlink.heartbeat import statustext
from autopilot.mavlink.hil_codec import HilCodec
from autopilot.mavlink.messages import MessageRegistry
from autopilot.mavlink.service import Outbox, mavlink
from autopilot.mavlink.wire_ints import i16, i32, u16, u64
from autopilot.model.datatypes import ActuatorCommand, ActuatorSample, NavState, TruthState
from autopilot.model.frames import euler_ned_from_w, frd_from_b, ned_from_w, quat_ned_from_w
from autopilot.model.geo import Home
from autopilot.params.store import ParamStore

__all__ = ["TelemetrySnapshot", "EstimatorSummary", "ControllerSummary", "SensorHealth", "TelemetryService",
           "PWM_MIN", "PWM_MID", "PWM_SPAN"]

M = mavlink
PWM_MIN = 1000  # SERVO_OUTPUT_RAW convention [µs]: 1000 = off / -full, 2000 = full
PWM_MID = 1500
PWM_SPAN = 1000
UINT16_MAX = 65535
NAME_LEN = 10  # NAMED_VALUE_FLOAT.name is char[10]
#: NAMED_VALUE_FLOAT names of the INDI increments (ΔL, ΔM, ΔN body moments, ΔX, ΔZ forces).
INCREMENT_NAMES = ("indi_dL", "indi_dM", "indi_dN", "indi_dX", "indi_dZ")
POS_TARGET_MASK_ALL_USED = 0  # the reference always carries position, velocity, acc, yaw, yaw rate


@dataclass(slots=True)
class EstimatorSummary:
    """Estimator health for SYS_STATUS / ESTIMATOR_STATUS. Variances in W (SI); test ratios
    are innovation / gate (< 1 passes); NaN = not available."""

    ok: bool
    attitude_ok: bool
    velocity_ok: bool
    position_ok: bool
    pos_var_m2: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    vel_var: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    att_var_rad2: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    vel_ratio: float = math.nan
    pos_horiz_ratio: float = math.nan
    pos_vert_ratio: float = math.nan
    mag_ratio: float = math.nan

    @classmethod
    def from_ekf_health(cls, h) -> EstimatorSummary:
        """From :class:`autopilot.estimation.health.EkfHealth` (duck-typed): the error-state
        covariance diagonal is ``δp (0:3), δv (3:6), δθ (6:9), ...``; the fix, baro and mag
        test ratios map to the horizontal position, vertical position and mag ratios."""
        d = [float(x) for x in h.cov_diag]
        up = bool(h.initialised) and not h.diverged
        return cls(ok=up and not h.starved, attitude_ok=up and not h.starved_imu,
                   velocity_ok=up and not h.starved, position_ok=up and not h.starved_fix,
                   pos_var_m2=tuple(d[0:3]), vel_var=tuple(d[3:6]), att_var_rad2=tuple(d[6:9]),
                   pos_horiz_ratio=float(h.fix.test_ratio), pos_vert_ratio=float(h.baro.test_ratio),
                   mag_ratio=float(h.mag.test_ratio))


@dataclass(slots=True)
class SensorHealth:
    """Which simulated sensors are delivering (present) and plausible (healthy); ``actuators``:
    no motor, servo or blade pitch found failed (design.md §5.4)."""

    gyro: bool = True
    accel: bool = True
    mag: bool = True
    baro: bool = True
    vision: bool = True
    gps_present: bool = False
    gps: bool = False
    actuators: bool = True


@dataclass(slots=True)
class ControllerSummary:
    """Controller internals: the lateral adaptive term v_ad (paper §4.2.3), the INDI
    increments (one per actuator channel), the saturation flag, the actuator command sent."""

    v_ad: float
    increments: tuple[float, ...]
    saturated: bool
    actuators: ActuatorCommand | None
    increment_names: tuple[str, ...] = INCREMENT_NAMES
    act_measured: bool = False  # INDI flew on the measured actuator state this step (NI_ACT_FB = 1)

    @classmethod
    def from_control(cls, c, actuators: ActuatorCommand | None) -> ControllerSummary:
        """From :class:`autopilot.control.controller.ControlOutput` (duck-typed): the INDI
        increments are Δτ = (ΔL, ΔM, ΔN) [N·m] and (ΔX, ΔZ) [N] (paper Eq. 17, 24)."""
        return cls(v_ad=float(c.v_ad), increments=tuple(float(x) for x in (*c.delta_tau, *c.delta_force)),
                   saturated=bool(c.saturated), actuators=actuators,
                   act_measured=bool(getattr(c, "act_measured", False)))


@dataclass(slots=True)
class TelemetrySnapshot:
    """Everything telemetry reads, filled by the shell once per vehicle step."""

    time_us: int
    nav: NavState | None
    vehicle: VehicleOutput | None
    estimator: EstimatorSummary | None = None
    controller: ControllerSummary | None = None
    sensors: SensorHealth | None = None
    truth: TruthState | None = None  # the plant's latest HIL_STATE_QUATERNION (None: none yet)
    actuator_sample: ActuatorSample | None = None  # the step's ESC/servo telemetry from the plant


def _ms(t_us: int) -> int:
    return (int(t_us) // 1000) & 0xFFFFFFFF


def _f(x) -> float:
    return float(x) if x is not None and math.isfinite(float(x)) else math.nan


class TelemetryService:
    """Streams the snapshot (module doc). ``update`` each step, ``tick`` after it."""

    def __init__(self, outbox: Outbox, registry: MessageRegistry, params: ParamStore, home: Home):
        self.outbox, self.registry, self.params, self.home = outbox, registry, params, home
        self._snap: TelemetrySnapshot | None = None
        self._build: Callable[[], TelemetrySnapshot] | None = None
        self._pending_events: list = []
        self._text_id = 0  # STATUSTEXT.id for chunked texts
        #: False while the shell finds the simulator link lost (design.md §6.3): SYS_STATUS
        #: then reports the simulated sensors, the AHRS and the pre-arm check unhealthy.
        self.sim_link_ok = True
        streams = [
            (M.MAVLINK_MSG_ID_SYS_STATUS, self.sys_status, "SR_SYS_STATUS"),
            (M.MAVLINK_MSG_ID_ATTITUDE, self.attitude, "SR_ATTITUDE"),
            (M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, self.attitude_quaternion, "SR_ATT_QUAT"),
            (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, self.local_position, "SR_LOCAL_POS"),
            (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, self.global_position, "SR_GLOBAL_POS"),
            (M.MAVLINK_MSG_ID_HOME_POSITION, self.home_position, "SR_HOME_POS"),
            (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, self.extended_sys_state, "SR_EXT_STATE"),
            (M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, self.position_target, "SR_POS_TARGET"),
            (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, self.servo_output_raw, "SR_ACTUATORS"),
            (M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, self.actuator_output_status, "SR_ACTUATORS"),
            (MAVLINK_MSG_ID_ESC_STATUS, self.esc_status, "SR_ACTUATORS"),
            (M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, self.estimator_status, "SR_EST_STATUS"),
            (M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, self.named_values, "SR_NAMED_VALUE"),
            (M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, self.hil_state_quaternion, "SR_TRUTH"),
        ]
        self._codec = HilCodec(home)
        for msg_id, fn, rate in streams:
            registry.register_stream(msg_id, lambda now, fn=fn: fn(), lambda rate=rate: params[rate])

    # --- Service ----------------------------------------------------------------------------
    @property
    def snap(self) -> TelemetrySnapshot | None:
        """The latest snapshot (built now if it was handed over lazily)."""
        if self._build is not None:
            self._snap, self._build = self._build(), None
        return self._snap

    @snap.setter
    def snap(self, snap: TelemetrySnapshot | None) -> None:
        self._snap, self._build = snap, None

    def update(self, snap: TelemetrySnapshot) -> None:
        self.snap = snap
        if snap.vehicle is not None:
            self._pending_events.extend(snap.vehicle.events)

    def update_lazy(self, build: Callable[[], TelemetrySnapshot], vehicle: VehicleOutput | None) -> None:
        """``update(build())``, except that ``build`` runs only when a stream or a request reads
        the snapshot (most steps emit nothing). ``build`` must return this step's snapshot whenever
        it is called (capture the step's values); ``vehicle`` is its VehicleOutput (the events)."""
        self._snap, self._build = None, build
        if vehicle is not None:
            self._pending_events.extend(vehicle.events)

    def handle(self, msg, peer, now_us: int) -> bool:
        return False

    def tick(self, now_us: int) -> None:
        """STATUSTEXT for the vehicle events since the last tick (streams: the registry)."""
        events, self._pending_events = self._pending_events, []
        self.report(events)

    def report(self, events) -> None:
        """STATUSTEXT for ``events`` (VehicleEvents) now."""
        for e in events:
            self._text_id = self._text_id % UINT16_MAX + 1
            for m in statustext(e.text, e.severity, self._text_id):
                self.outbox.send(m)

    # --- messages (each returns a list: empty when there is nothing to say yet) ----------------
    def sys_status(self) -> list:
        s = self.snap
        if s is None:
            return []
        sens = s.sensors or SensorHealth()
        v, est = s.vehicle, s.estimator
        bits = {M.MAV_SYS_STATUS_SENSOR_3D_GYRO: sens.gyro, M.MAV_SYS_STATUS_SENSOR_3D_ACCEL: sens.accel,
                M.MAV_SYS_STATUS_SENSOR_3D_MAG: sens.mag,
                M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: sens.baro,
                M.MAV_SYS_STATUS_SENSOR_VISION_POSITION: sens.vision}
        present = sum(bits)
        health = sum(b for b, ok in bits.items() if ok)
        if sens.gps_present:
            present |= M.MAV_SYS_STATUS_SENSOR_GPS
            health |= M.MAV_SYS_STATUS_SENSOR_GPS if sens.gps else 0
        enabled = present | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_PREARM_CHECK
        control = (M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                   | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | M.MAV_SYS_STATUS_SENSOR_PROPULSION)
        present |= control | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_PREARM_CHECK
        if v is not None and v.armed:
            enabled |= control
        saturated = s.controller is not None and s.controller.saturated
        # a failed actuator (design.md §5.4): the outputs and the propulsion are not healthy
        # for the rest of the flight; saturation clears the outputs' bit while it lasts
        sick = 0 if sens.actuators else (M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                                         | M.MAV_SYS_STATUS_SENSOR_PROPULSION)
        if saturated:
            sick |= M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        health |= control & ~sick
        if est is not None and est.ok:
            health |= M.MAV_SYS_STATUS_AHRS
        if v is not None and v.prearm_ok:
            health |= M.MAV_SYS_STATUS_PREARM_CHECK
        if not self.sim_link_ok:  # no sensor data: the last step's health no longer holds
            health &= ~(sum(bits) | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_AHRS
                        | M.MAV_SYS_STATUS_PREARM_CHECK)
        if self._geofence_on():  # PX4: present and enabled with a fence, healthy unless breached
            present |= M.MAV_SYS_STATUS_GEOFENCE
            enabled |= M.MAV_SYS_STATUS_GEOFENCE
            if v is None or "geofence" not in v.failsafes:
                health |= M.MAV_SYS_STATUS_GEOFENCE
        return [M.MAVLink_sys_status_message(present, enabled, health, 0, UINT16_MAX, -1, -1,
                                             0, 0, 0, 0, 0, 0)]

    def _geofence_on(self) -> bool:
        """A fence is set: an action (GF_ACTION not none) and a horizontal or vertical limit."""
        p = self.params
        return int(p["GF_ACTION"]) != 0 and (p["GF_MAX_HOR_DIST"] > 0 or p["GF_MAX_VER_DIST"] > 0)

    def attitude(self) -> list:
        n = self.snap.nav if self.snap else None
        if n is None:
            return []
        roll, pitch, yaw = euler_ned_from_w(*n.euler)
        p, q, r = frd_from_b(n.omega_B)
        return [M.MAVLink_attitude_message(_ms(n.time_us), roll, pitch, yaw, p, q, r)]

    def attitude_quaternion(self) -> list:
        n = self.snap.nav if self.snap else None
        if n is None:
            return []
        q = quat_ned_from_w(n.q_WB)
        p, qq, r = frd_from_b(n.omega_B)
        return [M.MAVLink_attitude_quaternion_message(_ms(n.time_us), *map(float, q), p, qq, r,
                                                      [1.0, 0.0, 0.0, 0.0])]

    def hil_state_quaternion(self) -> list:
        """The plant's ground truth, re-sent as it came (HIL_STATE_QUATERNION: NED/FRD, the
        plant's time_usec); nothing before the plant has sent one."""
        t = self.snap.truth if self.snap else None
        if t is None or t.time_us < 0 or not math.isfinite(float(t.q_WB[0])):
            return []
        return [self._codec.encode_truth(t)]

    def local_position(self) -> list:
        n = self.snap.nav if self.snap else None
        if n is None:
            return []
        x, y, z = ned_from_w(n.pos_W)
        vx, vy, vz = ned_from_w(n.vel_W)
        return [M.MAVLink_local_position_ned_message(_ms(n.time_us), x, y, z, vx, vy, vz)]

    def global_position(self) -> list:
        n = self.snap.nav if self.snap else None
        if n is None:
            return []
        north, east, down = ned_from_w(n.pos_W)
        lat, lon, alt = map(float, self.home.to_global(north, east, down))  # Python floats: inf, no warning
        vx, vy, vz = map(float, ned_from_w(n.vel_W))
        hdg_cdeg = math.degrees(float(euler_ned_from_w(*n.euler)[2])) * 100.0  # inf for a huge yaw
        hdg = int(round(hdg_cdeg)) % 36000 if math.isfinite(hdg_cdeg) else UINT16_MAX
        return [M.MAVLink_global_position_int_message(
            _ms(n.time_us), i32(lat * 1e7), i32(lon * 1e7), i32(alt * 1000.0),
            i32(-float(down) * 1000.0), i16(vx * 100.0), i16(vy * 100.0), i16(vz * 100.0), hdg)]

    def home_position(self) -> list:
        h = self.home
        t = self.snap.time_us if self.snap else 0
        return [M.MAVLink_home_position_message(i32(h.lat_deg * 1e7), i32(h.lon_deg * 1e7),
                                                i32(h.alt_m * 1000.0), 0.0, 0.0, 0.0,
                                                [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, u64(int(t)))]

    def extended_sys_state(self) -> list:
        v = self.snap.vehicle if self.snap else None
        landed = M.MAV_LANDED_STATE_UNDEFINED if v is None else v.landed_state
        return [M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed)]

    def position_target(self) -> list:
        s = self.snap
        if s is None or s.vehicle is None or s.vehicle.ref is None:
            return []
        r = s.vehicle.ref
        x, y, z = ned_from_w(r.pos_W)
        vx, vy, vz = ned_from_w(r.vel_W)
        ax, ay, az = ned_from_w(r.acc_W)
        return [M.MAVLink_position_target_local_ned_message(
            _ms(s.time_us), M.MAV_FRAME_LOCAL_NED, POS_TARGET_MASK_ALL_USED, x, y, z, vx, vy, vz, ax, ay, az,
            -float(r.psi), -float(r.psi_dot))]

    def _actuators(self) -> ActuatorCommand | None:
        c = self.snap.controller if self.snap else None
        return None if c is None else c.actuators

    def servo_output_raw(self) -> list:
        a = self._actuators()
        if a is None:
            return []
        unsigned = [a.w1, a.w3]
        pwm = [PWM_MIN + PWM_SPAN * min(max(u, 0.0), 1.0) for u in unsigned]
        signed = [PWM_MID + 0.5 * PWM_SPAN * min(max(s, -1.0), 1.0)
                  for s in (a.tail, a.a1, a.a3, a.b1, a.b2, a.b3)]
        ch = [u16(v, unknown=0) for v in (pwm[0], signed[0], pwm[1], *signed[1:])]  # NaN: 0
        return [M.MAVLink_servo_output_raw_message(int(a.time_us) & 0xFFFFFFFF, 0, *ch)]

    def actuator_output_status(self) -> list:
        a = self._actuators()
        if a is None:
            return []
        vals = [float(x) for x in a.as_array()]
        vals += [0.0] * (32 - len(vals))
        return [M.MAVLink_actuator_output_status_message(u64(int(a.time_us)), len(a.as_array()), vals)]

    def esc_status(self) -> list:
        """ESC_STATUS: the rotor speeds the plant's ESCs measured this step (rpm, tail signed)."""
        s = self.snap
        if s is None or s.actuator_sample is None:
            return []
        return actuator_telemetry.telemetry_messages(s.actuator_sample)[:1]

    def estimator_status(self) -> list:
        s = self.snap
        if s is None or s.estimator is None:
            return []
        e = s.estimator
        flags = 0
        if e.attitude_ok:
            flags |= M.ESTIMATOR_ATTITUDE
        if e.velocity_ok:
            flags |= M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT
        if e.position_ok:
            flags |= M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_VERT_ABS | M.ESTIMATOR_PRED_POS_HORIZ_REL
        var = e.pos_var_m2
        h2 = var[0] + var[1]
        h_acc = math.sqrt(h2) if all(map(math.isfinite, var)) and h2 >= 0 else math.nan
        v_acc = math.sqrt(var[2]) if math.isfinite(var[2]) and var[2] >= 0 else math.nan
        return [M.MAVLink_estimator_status_message(
            u64(int(s.time_us)), flags, _f(e.vel_ratio), _f(e.pos_horiz_ratio), _f(e.pos_vert_ratio),
            _f(e.mag_ratio), math.nan, math.nan, h_acc, v_acc)]

    def named_values(self) -> list:
        s = self.snap
        if s is None or s.controller is None:
            return []
        c, t = s.controller, _ms(s.time_us)
        names = c.increment_names if len(c.increment_names) == len(c.increments) else \
            tuple(f"indi_du{i}" for i in range(len(c.increments)))
        items = [("v_ad", c.v_ad), *zip(names, c.increments)]
        items.append(("sat", 1.0 if c.saturated else 0.0))
        items.append(("act_meas", 1.0 if c.act_measured else 0.0))
        return [M.MAVLink_named_value_float_message(t, name.encode()[:NAME_LEN], float(val))
                for name, val in items]

