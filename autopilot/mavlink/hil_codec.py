"""The simulator-link messages <-> the shared datatypes (design.md §2, §6.1).

Both ends of the lockstep link use this module: the plant (``sitl.link``) encodes a
:class:`~autopilot.model.datatypes.SensorFrame` and decodes the autopilot's actuator message; the
autopilot (``autopilot.mavlink.simlink``) does the reverse. It is pure: pymavlink message
objects in and out (and, on the lockstep path, wire bytes out and raw payload tuples in), no
sockets, no clocks; the MAVLink 2 framing and parsing is :mod:`autopilot.mavlink.framing`. The
NED/FRD <-> paper-frame conversion is done with :mod:`autopilot.model.frames`, the only place it is
written.

Messages (PX4 simulator interface, mavlink.io common set):

* HIL_SENSOR (the step trigger): ``time_usec`` = simulation time; accelerometer
  (specific force) and gyro in FRD; magnetometer [gauss] FRD; ``abs_pressure`` [hPa],
  ``pressure_alt`` [m AMSL], ``temperature`` [degC, ISA at that altitude];
  ``fields_updated`` as PX4's ``SensorSource`` bits (accel 0b111, gyro 0b111000,
  mag 0b111000000, baro 0b1101000000000), set only for what was sampled this step.
  Fields not updated carry NaN.
* VISION_POSITION_ESTIMATE (the position fix): ``usec`` = measurement time; x, y, z NED;
  roll, pitch, yaw NaN (not measured); ``covariance`` is the row-major upper triangle of
  the 6x6 pose covariance: position variances on the diagonal (indices 0, 6, 11), zero
  cross terms, NaN for the unmeasured attitude diagonal (15, 18, 20).
* HIL_GPS (optional): lat/lon [degE7], alt [mm AMSL], eph/epv [cm], velocities [cm/s] NED,
  course [cdeg].
* HIL_STATE_QUATERNION (ground truth, for logging and scoring): attitude quaternion
  FRD -> NED (w, x, y, z), body rates FRD, lat/lon [degE7] and alt [mm AMSL] about the home,
  velocity [cm/s] NED, inertial acceleration [mG] NED. The wire quantises position to about
  1 cm horizontally (1e-7 deg), 1 mm vertically, velocity to 1 cm/s, acceleration to 1 mG.
* ODOMETRY (optional, "precise truth"): the same ground truth at float32 precision (position
  and velocity NED, both frame ids MAV_FRAME_LOCAL_NED, quaternion, body rates FRD), sent right
  after HIL_STATE_QUATERNION when the plant is asked to; the decoder takes the acceleration
  from HIL_STATE_QUATERNION. For truth-feedback test runs; a PX4 would fuse it as vision.
* ESC_STATUS and ACTUATOR_OUTPUT_STATUS (the actuator telemetry, when the plant sends it):
  the measured rotor speeds [rpm] and tilt angles [rad] at the step's time
  (:mod:`autopilot.mavlink.actuator_telemetry`), sent just before HIL_SENSOR.
* HIL_ACTUATOR_CONTROLS (the answer): controls[0] = w1, [1] = tail s, [2] = w3, [3] = a1,
  [4] = a3, [5] = b1, [6] = b2, [7] = b3 (blade-pitch offsets, 0 = nominal pitch; the
  :class:`~autopilot.model.datatypes.ActuatorCommand` channel map, docs/mavlink.md); ``mode`` carries
  MAV_MODE_FLAG_SAFETY_ARMED when armed; ``flags`` bit 0 = lockstep; ``time_usec`` echoes the
  HIL_SENSOR it answers.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink import actuator_telemetry
from autopilot.mavlink.framing import message_from_fields, pack, pack_payload, payload_fields
from autopilot.mavlink.wire_ints import i32
from autopilot.model import frames
from autopilot.model.datatypes import (
    ActuatorCommand,
    BaroSample,
    GpsFix,
    ImuSample,
    MagSample,
    PositionFix,
    SensorFrame,
    TruthState,
)
from autopilot.model.geo import Home

__all__ = [
    "mavlink",
    "FIELDS_ACCEL",
    "FIELDS_GYRO",
    "FIELDS_MAG",
    "FIELDS_BARO",
    "LOCKSTEP_FLAG",
    "UNKNOWN_TRUTH",
    "HilCodec",
    "encode_actuators",
    "encode_actuators_bytes",
    "decode_actuators",
    "decode_actuators_raw",
]

#: PX4 ``SensorSource`` bits of HIL_SENSOR.fields_updated (simulator_mavlink.cpp).
FIELDS_ACCEL = 0b111
FIELDS_GYRO = 0b111000
FIELDS_MAG = 0b111000000
FIELDS_BARO = 0b1101000000000  # abs_pressure, pressure_alt, temperature
#: HIL_ACTUATOR_CONTROLS.flags bit 0 (HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP).
LOCKSTEP_FLAG = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
#: Standard gravity: the "G" of the mG unit of HIL_STATE_QUATERNION [m/s²].
G0_STANDARD = 9.80665
#: ISA sea-level temperature [degC] and lapse rate [K/m] (HIL_SENSOR.temperature).
ISA_T0_C = 15.0
ISA_LAPSE_K_PER_M = 0.0065
#: Satellites reported in HIL_GPS (a simulated 3D fix).
GPS_SATELLITES = 12
GPS_FIX_3D = 3
_UINT16_UNKNOWN = 65535
_INT16_MAX = 32767
_DEGE7 = 1e7
_N_CONTROLS = 16

#: Placeholder truth before the first HIL_STATE_QUATERNION (time_us = -1, NaN values).
UNKNOWN_TRUTH = TruthState(
    time_us=-1,
    pos_W=np.full(3, np.nan),
    vel_W=np.full(3, np.nan),
    q_WB=np.full(4, np.nan),
    omega_B=np.full(3, np.nan),
    accel_W=np.full(3, np.nan),
)


def _i16(x: float) -> int:
    """Round the Python float ``x`` to int16, saturating at ±32767; 0 if not finite (velocities and
    accelerations of HIL_STATE_QUATERNION). In range (NaN is not) ``round`` alone is the answer."""
    if -32767.0 <= x <= 32767.0:
        return round(x)
    if not math.isfinite(x):
        return 0
    return _INT16_MAX if x > 0.0 else -_INT16_MAX


def _u16(x: float) -> int:
    """Round the Python float ``x`` to uint16 below the 'unknown' value 65535, saturating;
    65534 if not finite (the clamp of the unknown value)."""
    if 0.0 <= x <= 65534.0:
        return round(x)
    if not math.isfinite(x):
        return _UINT16_UNKNOWN - 1
    return _UINT16_UNKNOWN - 1 if x > 0.0 else 0


class HilCodec:
    """Encoder/decoder of the simulator-link messages about one home (design.md §6.1).

    Parameters
    ----------
    home : Home
        The local origin for the geodetic fields (HIL_GPS, HIL_STATE_QUATERNION) and the
        barometric altitude AMSL. Both ends must use the same home.
    sensor_id : int
        HIL_SENSOR / HIL_GPS ``id`` (instance of the simulated sensor).
    """

    def __init__(self, home: Home, sensor_id: int = 0) -> None:
        self.home = home
        self.sensor_id = sensor_id

    # --- plant -> autopilot -------------------------------------------------------------
    def encode_frame(self, frame: SensorFrame, airspeed_mps: float = 0.0, with_truth: bool = True,
                     precise_truth: bool = False) -> list[mavlink.MAVLink_message]:
        """All messages of one step in send order: fix, GPS, truth (HIL_STATE_QUATERNION, then
        ODOMETRY if ``precise_truth``), the actuator telemetry (ESC_STATUS, ACTUATOR_OUTPUT_STATUS)
        if the frame has it, and HIL_SENSOR last."""
        out: list[mavlink.MAVLink_message] = []
        if frame.fix is not None:
            out.append(self.encode_fix(frame.fix))
        if frame.gps is not None:
            out.append(self.encode_gps(frame.gps))
        if with_truth:
            out.append(self.encode_truth(frame.truth, airspeed_mps))
            if precise_truth:
                out.append(self.encode_truth_odometry(frame.truth))
        if frame.actuators is not None:
            out.extend(actuator_telemetry.telemetry_messages(frame.actuators))
        out.append(self.encode_sensor(frame.imu, frame.mag, frame.baro))
        return out

    # --- encoding: one implementation per message, its payload fields in wire order; the message
    # objects are built from them (framing.message_from_fields), the lean path packs them directly
    def encode_sensor(self, imu: ImuSample, mag: MagSample | None,
                      baro: BaroSample | None) -> mavlink.MAVLink_hil_sensor_message:
        """HIL_SENSOR for ``imu.time_us`` (the step time), FRD, PX4 fields_updated bits."""
        return message_from_fields(mavlink.MAVLink_hil_sensor_message, self._sensor_fields(imu, mag, baro))

    def _sensor_fields(self, imu: ImuSample, mag: MagSample | None, baro: BaroSample | None) -> tuple:
        # FRD: frames.frd_from_b multiplies by (1, -1, -1)
        a0, a1, a2 = _floats(imu.accel_B)
        g0, g1, g2 = _floats(imu.gyro_B)
        fields = FIELDS_ACCEL | FIELDS_GYRO
        m0 = m1 = m2 = math.nan
        if mag is not None:
            m0, m1, m2 = _floats(mag.field_B)
            m0, m1, m2 = m0 * 1.0, m1 * -1.0, m2 * -1.0
            fields |= FIELDS_MAG
        p_hpa = alt_amsl = temp_c = math.nan
        if baro is not None:
            p_hpa = baro.pressure_hpa
            alt_amsl = self.home.alt_m + baro.alt_m
            temp_c = ISA_T0_C - ISA_LAPSE_K_PER_M * alt_amsl
            fields |= FIELDS_BARO
        return (imu.time_us, a0 * 1.0, a1 * -1.0, a2 * -1.0, g0 * 1.0, g1 * -1.0, g2 * -1.0,
                m0, m1, m2, p_hpa, math.nan, alt_amsl, temp_c, fields, self.sensor_id)

    def encode_fix(self, fix: PositionFix,
                   reset_counter: int | None = None) -> mavlink.MAVLink_vision_position_estimate_message:
        """VISION_POSITION_ESTIMATE: NED position at the measurement time, attitude NaN;
        ``reset_counter`` the fix's own unless given."""
        return message_from_fields(mavlink.MAVLink_vision_position_estimate_message,
                                   self._fix_fields(fix, reset_counter))

    @staticmethod
    def _fix_fields(fix: PositionFix, reset_counter: int | None) -> tuple:
        if reset_counter is None:
            reset_counter = fix.reset_counter
        reset_counter = int(reset_counter) & 0xFF
        x, y, z = _floats(fix.pos_W)
        v0, v1, v2 = _floats(fix.var_m2)
        nan = math.nan
        # the covariance's upper triangle: position variances at 0, 6, 11, NaN at 15, 18, 20
        return (fix.time_us, x * 1.0, y * -1.0, z * -1.0, nan, nan, nan,
                v0, 0.0, 0.0, 0.0, 0.0, 0.0, v1, 0.0, 0.0, 0.0, 0.0, v2, 0.0, 0.0, 0.0,
                nan, 0.0, 0.0, nan, 0.0, nan, reset_counter)

    def encode_gps(self, gps: GpsFix) -> mavlink.MAVLink_hil_gps_message:
        """HIL_GPS: a 3D fix with NED velocity in cm/s and the course over ground."""
        vn, ve, vd = frames.ned_from_w(gps.vel_W).tolist()
        ground = math.hypot(vn, ve)
        cog = _UINT16_UNKNOWN if ground == 0.0 else int(round(math.degrees(math.atan2(ve, vn)) * 100)) % 36000
        return mavlink.MAVLink_hil_gps_message(
            gps.time_us, GPS_FIX_3D, int(round(gps.lat_deg * _DEGE7)), int(round(gps.lon_deg * _DEGE7)),
            int(round(gps.alt_m * 1000.0)), _u16(float(gps.eph_m) * 100.0), _u16(float(gps.epv_m) * 100.0),
            _u16(ground * 100.0), _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0), cog,
            GPS_SATELLITES, self.sensor_id, 0)

    def encode_truth(self, truth: TruthState,
                     airspeed_mps: float = 0.0) -> mavlink.MAVLink_hil_state_quaternion_message:
        """HIL_STATE_QUATERNION: ground truth in NED/FRD and MAVLink units."""
        return message_from_fields(mavlink.MAVLink_hil_state_quaternion_message,
                                   self._truth_fields(truth, airspeed_mps))

    def _truth_fields(self, truth: TruthState, airspeed_mps: float) -> tuple:
        # NED/FRD: frames.ned_from_w and frd_from_b multiply by (1, -1, -1), quat_ned_from_w negates y, z
        x, y, z = _floats(truth.pos_W)
        lat, lon, alt = self.home.to_global(x * 1.0, y * -1.0, z * -1.0)
        q0, q1, q2, q3 = _floats(truth.q_WB)
        w0, w1, w2 = _floats(truth.omega_B)
        v0, v1, v2 = _floats(truth.vel_W)
        c0, c1, c2 = _floats(truth.accel_W)
        k = 1000.0 / G0_STANDARD
        tas = _u16(float(airspeed_mps) * 100.0)
        return (truth.time_us, q0, q1, -q2, -q3, w0 * 1.0, w1 * -1.0, w2 * -1.0, i32(lat * _DEGE7),
                i32(lon * _DEGE7), i32(alt * 1000.0), _i16(v0 * 1.0 * 100.0),
                _i16(v1 * -1.0 * 100.0), _i16(v2 * -1.0 * 100.0), tas, tas, _i16(c0 * 1.0 * k),
                _i16(c1 * -1.0 * k), _i16(c2 * -1.0 * k))

    def encode_truth_odometry(self, truth: TruthState) -> mavlink.MAVLink_odometry_message:
        """ODOMETRY carrying the ground truth at float32 precision (NED position and velocity)."""
        p = frames.ned_from_w(truth.pos_W).tolist()
        v = frames.ned_from_w(truth.vel_W).tolist()
        w = frames.frd_from_b(truth.omega_B).tolist()
        unknown = [math.nan] + [0.0] * 20
        return mavlink.MAVLink_odometry_message(
            truth.time_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED, p[0], p[1], p[2],
            frames.quat_ned_from_w(truth.q_WB).tolist(), v[0], v[1], v[2], w[0], w[1], w[2], unknown, unknown,
            0, mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100)

    def decode_truth_odometry(self, msg, accel_W: np.ndarray) -> TruthState:
        """ODOMETRY (as :meth:`encode_truth_odometry` writes it) -> TruthState; ``accel_W`` is
        taken from the step's HIL_STATE_QUATERNION."""
        return TruthState(
            time_us=msg.time_usec,
            pos_W=frames.w_from_ned((msg.x, msg.y, msg.z)),
            vel_W=frames.w_from_ned((msg.vx, msg.vy, msg.vz)),
            q_WB=frames.quat_w_from_ned(msg.q),
            omega_B=frames.b_from_frd((msg.rollspeed, msg.pitchspeed, msg.yawspeed)),
            accel_W=accel_W,
        )

    def decode_gps(self, msg) -> GpsFix:
        """HIL_GPS -> GpsFix (geodetic position, W velocity)."""
        return GpsFix(msg.time_usec, msg.lat / _DEGE7, msg.lon / _DEGE7, msg.alt / 1000.0,
                      frames.w_from_ned((msg.vn / 100.0, msg.ve / 100.0, msg.vd / 100.0)),
                      msg.eph / 100.0, msg.epv / 100.0)

    # --- the lean path: wire bytes and raw payload tuples, no pymavlink message objects ------
    def encode_frame_bytes(self, mav: mavlink.MAVLink, frame: SensorFrame, airspeed_mps: float = 0.0,
                           with_truth: bool = True, precise_truth: bool = False) -> bytes:
        """One datagram with the messages of :meth:`encode_frame`, packed from ``mav`` (advancing its
        sequence per message): byte for byte ``b"".join(pack(mav, m) for m in encode_frame(...))``,
        with HIL_SENSOR, VISION_POSITION_ESTIMATE and HIL_STATE_QUATERNION packed directly."""
        if mav.signing.sign_outgoing:
            return b"".join(pack(mav, m) for m in self.encode_frame(frame, airspeed_mps, with_truth,
                                                                    precise_truth))
        parts = []
        if frame.fix is not None:
            parts.append(self._fix_bytes(mav, frame.fix))
        if frame.gps is not None:
            parts.append(pack(mav, self.encode_gps(frame.gps)))
        if with_truth:
            parts.append(self._truth_bytes(mav, frame.truth, airspeed_mps))
            if precise_truth:
                parts.append(pack(mav, self.encode_truth_odometry(frame.truth)))
        if frame.actuators is not None:
            parts.append(actuator_telemetry.telemetry_bytes(mav, frame.actuators))
        parts.append(self._sensor_bytes(mav, frame.imu, frame.mag, frame.baro))
        return b"".join(parts)

    def _sensor_bytes(self, mav, imu: ImuSample, mag: MagSample | None, baro: BaroSample | None) -> bytes:
        payload = _S_SENSOR.pack(*self._sensor_fields(imu, mag, baro))
        return pack_payload(mav, _ID_SENSOR, _CRC_SENSOR, payload)

    def _fix_bytes(self, mav, fix: PositionFix, reset_counter: int | None = None) -> bytes:
        return pack_payload(mav, _ID_FIX, _CRC_FIX, _S_FIX.pack(*self._fix_fields(fix, reset_counter)))

    def _truth_bytes(self, mav, truth: TruthState, airspeed_mps: float) -> bytes:
        payload = _S_TRUTH.pack(*self._truth_fields(truth, airspeed_mps))
        return pack_payload(mav, _ID_TRUTH, _CRC_TRUTH, payload)

    # --- decoding: one implementation on the raw payload tuples (framing.WireParser ``raw_ids``,
    # the fields in wire order, arrays flattened); a pymavlink message is decoded through the same
    # tuple (:func:`~autopilot.mavlink.framing.payload_fields`), so both give the same bits.
    def decode_sensor(self, msg) -> tuple[ImuSample, MagSample | None, BaroSample | None]:
        """HIL_SENSOR message -> (imu, mag or None, baro or None): :meth:`decode_sensor_raw`."""
        return self.decode_sensor_raw(payload_fields(msg))

    def decode_fix(self, msg) -> PositionFix:
        """VISION_POSITION_ESTIMATE message -> PositionFix: :meth:`decode_fix_raw`."""
        return self.decode_fix_raw(payload_fields(msg))

    def decode_truth(self, msg) -> TruthState:
        """HIL_STATE_QUATERNION message -> TruthState: :meth:`decode_truth_raw`."""
        return self.decode_truth_raw(payload_fields(msg))

    def decode_frame(self, sensor_msg, fix_msg=None, gps_msg=None, truth: TruthState | None = None,
                     esc_msg=None, servo_msg=None) -> SensorFrame:
        """One step's messages -> SensorFrame: :meth:`decode_frame_raw`."""
        return self.decode_frame_raw(payload_fields(sensor_msg),
                                     None if fix_msg is None else payload_fields(fix_msg), gps_msg, truth,
                                     None if esc_msg is None else payload_fields(esc_msg),
                                     None if servo_msg is None else payload_fields(servo_msg))

    def decode_sensor_raw(self, t: tuple) -> tuple[ImuSample, MagSample | None, BaroSample | None]:
        """HIL_SENSOR payload tuple -> (imu, mag or None, baro or None), paper frames
        (:func:`frames.b_from_frd` multiplies by (1, -1, -1))."""
        time_us, xa, ya, za, xg, yg, zg, xm, ym, zm, p_hpa, _, p_alt, _, f, _ = t
        imu = ImuSample(time_us, np.array((xg * 1.0, yg * -1.0, zg * -1.0)),
                        np.array((xa * 1.0, ya * -1.0, za * -1.0)))
        mag = None
        if f & FIELDS_MAG == FIELDS_MAG:
            mag = MagSample(time_us, np.array((xm * 1.0, ym * -1.0, zm * -1.0)))
        baro = None
        if f & FIELDS_BARO == FIELDS_BARO:
            baro = BaroSample(time_us, p_alt - self.home.alt_m, p_hpa)
        return imu, mag, baro

    def decode_fix_raw(self, t: tuple) -> PositionFix:
        """VISION_POSITION_ESTIMATE payload tuple -> PositionFix (W frame, per-axis variance: the
        covariance diagonal at 0, 6, 11; the reset_counter, 0 from a sender without the
        extension)."""
        return PositionFix(t[0], np.array((t[1] * 1.0, t[2] * -1.0, t[3] * -1.0)),
                           np.array((t[7], t[13], t[18]), dtype=float), int(t[28]) if len(t) > 28 else 0)

    def decode_truth_raw(self, t: tuple) -> TruthState:
        """HIL_STATE_QUATERNION payload tuple -> TruthState (paper frames, SI)."""
        (time_us, q0, q1, q2, q3, p, q, r, lat, lon, alt, vx, vy, vz, _, _, xa, ya, za) = t
        n, e, d = self.home.to_local(lat / _DEGE7, lon / _DEGE7, alt / 1000.0)
        k = G0_STANDARD / 1000.0
        return TruthState(
            time_us=time_us,
            pos_W=np.array((n * 1.0, e * -1.0, d * -1.0)),
            vel_W=np.array((vx / 100.0 * 1.0, vy / 100.0 * -1.0, vz / 100.0 * -1.0)),
            q_WB=np.array((float(q0), float(q1), -float(q2), -float(q3))),
            omega_B=np.array((p * 1.0, q * -1.0, r * -1.0)),
            accel_W=np.array((float(xa) * 1.0 * k, float(ya) * -1.0 * k, float(za) * -1.0 * k)),
        )

    def decode_frame_raw(self, sensor: tuple, fix: tuple | None = None, gps_msg=None,
                         truth: TruthState | None = None, esc: tuple | None = None,
                         servo: tuple | None = None) -> SensorFrame:
        """One step -> SensorFrame from the HIL_SENSOR and VISION_POSITION_ESTIMATE payload tuples
        and the HIL_GPS message; ``truth`` is the latest decoded ground truth; ``esc`` and ``servo``
        the step's ESC_STATUS and ACTUATOR_OUTPUT_STATUS payload tuples (both or neither)."""
        imu, mag, baro = self.decode_sensor_raw(sensor)
        return SensorFrame(
            time_us=imu.time_us, imu=imu, mag=mag, baro=baro,
            fix=None if fix is None else self.decode_fix_raw(fix),
            gps=None if gps_msg is None else self.decode_gps(gps_msg),
            truth=UNKNOWN_TRUTH if truth is None else truth,
            actuators=(None if esc is None or servo is None
                       else actuator_telemetry.decode_telemetry_raw(esc, servo)),
        )


def _floats(v) -> list:
    """A 3- or 4-vector as a list of Python floats."""
    return v.tolist() if type(v) is _NDARRAY and v.dtype is _F64 else [float(x) for x in v]


_NDARRAY = np.ndarray
_F64 = np.dtype(np.float64)  # the dtype singleton of every float64 array


_ID_SENSOR = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
_ID_FIX = mavlink.MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE
_ID_TRUTH = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
_ID_ACT = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
_S_SENSOR = mavlink.MAVLink_hil_sensor_message.unpacker
_S_FIX = mavlink.MAVLink_vision_position_estimate_message.unpacker
_S_TRUTH = mavlink.MAVLink_hil_state_quaternion_message.unpacker
_S_ACT = mavlink.MAVLink_hil_actuator_controls_message.unpacker
_CRC_SENSOR = mavlink.MAVLink_hil_sensor_message.crc_extra
_CRC_FIX = mavlink.MAVLink_vision_position_estimate_message.crc_extra
_CRC_TRUTH = mavlink.MAVLink_hil_state_quaternion_message.crc_extra
_CRC_ACT = mavlink.MAVLink_hil_actuator_controls_message.crc_extra
_ZEROS_8 = (0.0,) * (_N_CONTROLS - 8)


# --- autopilot -> plant -------------------------------------------------------------------

def encode_actuators_bytes(mav: mavlink.MAVLink, cmd: ActuatorCommand) -> bytes:
    """``pack(mav, encode_actuators(cmd))``, byte for byte, packed directly."""
    if mav.signing.sign_outgoing:
        return pack(mav, encode_actuators(cmd))
    return pack_payload(mav, _ID_ACT, _CRC_ACT, _S_ACT.pack(*_actuator_fields(cmd)))


def encode_actuators(cmd: ActuatorCommand) -> mavlink.MAVLink_hil_actuator_controls_message:
    """HIL_ACTUATOR_CONTROLS in the §6.1 channel map, lockstep flag set."""
    return message_from_fields(mavlink.MAVLink_hil_actuator_controls_message, _actuator_fields(cmd))


def _actuator_fields(cmd: ActuatorCommand) -> tuple:
    """HIL_ACTUATOR_CONTROLS payload fields in wire order: time_usec, flags, controls[16], mode."""
    mode = mavlink.MAV_MODE_FLAG_HIL_ENABLED
    if cmd.armed:
        mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return (cmd.time_us, LOCKSTEP_FLAG, cmd.w1, cmd.tail, cmd.w3, cmd.a1, cmd.a3, cmd.b1, cmd.b2, cmd.b3,
            *_ZEROS_8, mode)


def decode_actuators_raw(t: tuple) -> ActuatorCommand:
    """HIL_ACTUATOR_CONTROLS payload tuple (time_usec, flags, controls[16], mode) -> ActuatorCommand.
    Non-finite channels read 0 and every channel is clipped to its range (rotors [0, 1], tail and
    tilts and pitches [-1, 1]): a plant never flies NaN (a NaN pitch channel reads 0, the nominal
    pitch)."""
    time_us, _, w1, tail, w3, a1, a3, b1, b2, b3 = t[:10]
    return ActuatorCommand(time_us, _unit_clip(w1), _sym_clip(tail), _unit_clip(w3), _sym_clip(a1),
                           _sym_clip(a3), bool(t[18] & _SAFETY_ARMED), _sym_clip(b1), _sym_clip(b2),
                           _sym_clip(b3))


_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def _unit_clip(v: float) -> float:
    """``min(1.0, max(0.0, v))`` for finite ``v``, 0 otherwise (the same branches as min/max, signed
    zeros included; NaN fails every comparison, ±inf is caught by the last one)."""
    if 0.0 < v < 1.0:
        return v
    return (1.0 if v >= 1.0 else 0.0) if math.isfinite(v) else 0.0


def _sym_clip(v: float) -> float:
    """``min(1.0, max(-1.0, v))`` for finite ``v``, 0 otherwise, as :func:`_unit_clip`."""
    if -1.0 < v < 1.0:
        return v
    return (1.0 if v >= 1.0 else -1.0) if math.isfinite(v) else 0.0


def decode_actuators(msg) -> ActuatorCommand:
    """HIL_ACTUATOR_CONTROLS message -> ActuatorCommand: :func:`decode_actuators_raw`."""
    return decode_actuators_raw(payload_fields(msg))
