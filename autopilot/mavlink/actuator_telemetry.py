"""The actuator telemetry of the simulator link: ESC_STATUS and ACTUATOR_OUTPUT_STATUS (design.md §6.1).

What real ESCs and servos report, sent by the plant every step before HIL_SENSOR and used by
the INDI loops with NI_ACT_FB = 1 (design.md §4.2):

* ESC_STATUS (common.xml id 291): ``index`` 0; ``rpm[4]`` the rotor speeds in the
  HIL_ACTUATOR_CONTROLS channel order, [0] left main ω1, [1] tail ω2 (negative: reversed, as
  the message defines), [2] right main ω3, [3] 0 (no fourth ESC); ``voltage`` and ``current``
  NaN (not simulated); ``time_usec`` the sample time. Whole rpm on the wire (0.105 rad/s).
* ACTUATOR_OUTPUT_STATUS (id 375): ``active`` = 0b11111; ``actuator[0]`` α1 and ``actuator[1]``
  α3, the tilt servos' measured shaft angles [rad] in the airframe's convention (design.md §3.1:
  positive tilts thrust forward; a servo angle, no frame conversion); ``actuator[2..4]`` the
  pitch servos' measured blade-pitch offsets δβ1, δβ2, δβ3 = β − β0 [rad] (left main, tail,
  right main; design.md §3.8; a sender without pitch servos sets only bits 0-1 and the pitches
  read 0, the nominal pitch); the other 27 are 0
  (unused, as the message defines). common.xml has no servo-angle message; this one carries
  "servo / motor output values" without a unit, and the unit is fixed here.

The pymavlink common dialect this project pins does not define ESC_STATUS, so it is defined
here as pymavlink's generator would (:class:`MAVLink_esc_status_message`, CRC_EXTRA 10, 57
bytes): byte for byte the frame of the mavlink.io definition (QGroundControl and MAVSDK decode it).
Pure: payload fields in and out, no sockets.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.framing import DialectMessage, pack_payload
from autopilot.model.datatypes import ActuatorSample, ActuatorState

__all__ = ["MAVLINK_MSG_ID_ESC_STATUS", "MAVLink_esc_status_message", "RPM_PER_RAD_S", "SERVO_ACTIVE",
           "esc_fields", "servo_fields", "telemetry_bytes", "telemetry_messages", "decode_telemetry_raw",
           "ESC_STATUS_SPEC_CLASSES"]

MAVLINK_MSG_ID_ESC_STATUS = 291
#: rpm per rad/s.
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
#: ACTUATOR_OUTPUT_STATUS.active: the two tilt servos (outputs 0 and 1), the three pitch servos (2-4).
SERVO_ACTIVE = 0b11111
#: The pitch servos' bits of ACTUATOR_OUTPUT_STATUS.active.
PITCH_ACTIVE = 0b11100
_INT32_MAX = 2**31 - 1
_NAN4 = (math.nan,) * 4
_ZEROS_27 = (0.0,) * 27


class MAVLink_esc_status_message(DialectMessage):
    """ESC information for higher rate streaming (common.xml ESC_STATUS, id 291)."""

    id = MAVLINK_MSG_ID_ESC_STATUS
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name = {"time_usec": "us", "rpm": "rpm", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<QiffB")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = "index"
    instance_offset = 56

    def __init__(self, index: int, time_usec: int, rpm, voltage, current):
        super().__init__(index, time_usec, rpm, voltage, current)

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(self.time_usec, *self.rpm, *self.voltage,
                                                                  *self.current, self.index),
                          force_mavlink1=force_mavlink1)


#: The classes the simulator link's parser needs plans for (:func:`framing.fast_specs`).
ESC_STATUS_SPEC_CLASSES = (MAVLink_esc_status_message, mavlink.MAVLink_actuator_output_status_message)
_ID_AOS = mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
_S_ESC = MAVLink_esc_status_message.unpacker
_S_AOS = mavlink.MAVLink_actuator_output_status_message.unpacker
_CRC_ESC = MAVLink_esc_status_message.crc_extra
_CRC_AOS = mavlink.MAVLink_actuator_output_status_message.crc_extra


def _rpm(omega: float) -> int:
    """rad/s -> whole rpm, saturating at int32; 0 if not finite."""
    v = omega * RPM_PER_RAD_S
    if -_INT32_MAX <= v <= _INT32_MAX:
        return round(v)
    if not math.isfinite(v):
        return 0
    return _INT32_MAX if v > 0 else -_INT32_MAX


def esc_fields(sample: ActuatorSample) -> tuple:
    """ESC_STATUS payload fields in wire order: time_usec, rpm[4], voltage[4], current[4], index."""
    s = sample.state
    return (sample.time_us, _rpm(s.omega1), _rpm(s.omega2), _rpm(s.omega3), 0, *_NAN4, *_NAN4, 0)


def servo_fields(sample: ActuatorSample) -> tuple:
    """ACTUATOR_OUTPUT_STATUS payload fields in wire order: time_usec, active, actuator[32]."""
    s = sample.state
    return (sample.time_us, SERVO_ACTIVE, s.alpha1, s.alpha3, s.dbeta1, s.dbeta2, s.dbeta3, *_ZEROS_27)


def telemetry_messages(sample: ActuatorSample) -> list:
    """ESC_STATUS, then ACTUATOR_OUTPUT_STATUS, as pymavlink message objects."""
    e = esc_fields(sample)
    a = servo_fields(sample)
    return [MAVLink_esc_status_message(e[13], e[0], list(e[1:5]), list(e[5:9]), list(e[9:13])),
            mavlink.MAVLink_actuator_output_status_message(a[0], a[1], list(a[2:]))]


def telemetry_bytes(mav, sample: ActuatorSample) -> bytes:
    """The two frames of :func:`telemetry_messages`, packed directly (unsigned links)."""
    return (pack_payload(mav, MAVLINK_MSG_ID_ESC_STATUS, _CRC_ESC, _S_ESC.pack(*esc_fields(sample)))
            + pack_payload(mav, _ID_AOS, _CRC_AOS, _S_AOS.pack(*servo_fields(sample))))


def decode_telemetry_raw(esc: tuple, servo: tuple) -> ActuatorSample:
    """ESC_STATUS and ACTUATOR_OUTPUT_STATUS payload tuples (checked by
    :func:`autopilot.mavlink.sim_samples.actuator_telemetry_ok`) -> ActuatorSample (rad/s, rad)."""
    k = 1.0 / RPM_PER_RAD_S
    if servo[1] & PITCH_ACTIVE == PITCH_ACTIVE:
        b1, b2, b3 = float(servo[4]), float(servo[5]), float(servo[6])
    else:
        b1 = b2 = b3 = 0.0
    return ActuatorSample(esc[0], ActuatorState(esc[1] * k, esc[2] * k, esc[3] * k, float(servo[2]),
                                                float(servo[3]), b1, b2, b3))
