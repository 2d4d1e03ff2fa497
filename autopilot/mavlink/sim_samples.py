"""What the autopilot accepts from the plant as a sample (design.md §6.1, §6.3 "Hostile input").

Pure checks on the raw payload tuples of :class:`autopilot.mavlink.framing.WireParser` (the
fields in wire order, arrays flattened) and on the pymavlink HIL_GPS / ODOMETRY objects; the
simulator link (:mod:`autopilot.mavlink.simlink`) drops what fails them and counts it:

* HIL_SENSOR: accelerometer and gyro finite when their ``fields_updated`` bits are set (a
  part whose bits are clear is lost, decoded as NaN: an injected IMU failure, design.md §3.9),
  the magnetometer when its bits are set, ``abs_pressure`` and ``pressure_alt`` when the baro
  bits are.
* the step's time (:func:`step_ok`): the plant steps one IMU period (10 ms) at a time and
  re-sends repeat the time; a sample more than :data:`MAX_SAMPLE_STEP_US` ahead of the last one
  is refused, and so is one behind it, except the plant's own restart, which rebuilds from
  ``t = 0`` (``sitl --on-reconnect reset``; a new plant process also starts at 0). Within
  those bounds, while the samples flow, a sample off the plant's cadence (:func:`in_cadence`:
  a jump ahead of more than 1.5 steps, or t = 0) is held until the plant re-sends it.
* VISION_POSITION_ESTIMATE: position finite, the variances used finite and >= 0.
* HIL_STATE_QUATERNION and ODOMETRY (the truth): the float fields finite.
* HIL_GPS: latitude within ±90°, longitude within ±180° (every other field is an integer).
* ESC_STATUS (actuator telemetry): ``index`` 0 (the first four ESCs: the Navig8 has three),
  every rpm within ±:data:`MAX_RPM`.
* ACTUATOR_OUTPUT_STATUS (the tilt servos): outputs 0 and 1 active, their angles finite and
  within ±π rad. (The autopilot core further checks both against the airframe's limits.)

Finite checks use ``s - s == 0.0`` on a sum of the fields: NaN or ±inf in any of them makes the
sum NaN or inf, and the difference NaN (float32 wire values cannot overflow a float64 sum).
"""

from __future__ import annotations

from autopilot.mavlink.hil_codec import FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG

FIELDS_IMU = FIELDS_ACCEL | FIELDS_GYRO

__all__ = ["MAX_SAMPLE_STEP_US", "CADENCE_WINDOW", "RESTART_TIME_US", "sensor_ok", "step_ok", "in_cadence",
           "fix_ok", "truth_ok", "gps_ok", "odometry_ok", "esc_ok", "servo_ok", "MAX_RPM"]

#: Largest forward step between two samples [µs]: 0.5 s, 50 IMU periods at 100 Hz (a plant at an
#: IMU rate down to 2 Hz still steps within it; vehicle time + 1e9 µs does not).
MAX_SAMPLE_STEP_US = 500_000
#: A sample up to this many of the plant's steps ahead of the last is its next step (the plant
#: steps one IMU period at a time; a rate that does not divide 1 s alternates by 1 µs).
CADENCE_WINDOW = 1.5
#: The time of the first sample after the plant's restart [µs] (sitl.link: the plant rebuilt).
RESTART_TIME_US = 0
#: Largest rotor speed an ESC_STATUS may report [rpm] (10x the Navig8's main-rotor limit).
MAX_RPM = 700_000
_PI = 3.141592653589793
_DEGE7_LAT = 900_000_000
_DEGE7_LON = 1_800_000_000


def sensor_ok(t: tuple) -> bool:
    """HIL_SENSOR payload tuple: the fields the decoder uses are finite."""
    f = t[14]
    if f & FIELDS_IMU == FIELDS_IMU:
        s = t[1] + t[2] + t[3] + t[4] + t[5] + t[6]
        if s - s != 0.0:
            return False
    else:   # a lost part's fields are not decoded (NaN), the other's must be finite
        s = (t[1] + t[2] + t[3] if f & FIELDS_ACCEL == FIELDS_ACCEL else 0.0) + (
            t[4] + t[5] + t[6] if f & FIELDS_GYRO == FIELDS_GYRO else 0.0)
        if s - s != 0.0:
            return False
    if f & FIELDS_MAG == FIELDS_MAG:
        s = t[7] + t[8] + t[9]
        if s - s != 0.0:
            return False
    if f & FIELDS_BARO == FIELDS_BARO:
        s = t[10] + t[12]
        if s - s != 0.0:
            return False
    return True


def in_cadence(t_us: int, last_us: int, step_us: int | None) -> bool:
    """Is ``t_us`` the plant's next step after ``last_us``: ahead by at most
    :data:`CADENCE_WINDOW` of its step ``step_us`` (None: not yet known, any forward step within
    :data:`MAX_SAMPLE_STEP_US`)? A sample off this cadence (a jump ahead, or back, t = 0
    included) while the samples flow is a step only once the plant re-sends it (design.md §6.3)."""
    if step_us is None:
        return last_us < t_us <= last_us + MAX_SAMPLE_STEP_US
    return last_us < t_us <= last_us + int(CADENCE_WINDOW * step_us)


def step_ok(t_us: int, last_us: int | None) -> str:
    """The sample time ``t_us`` after ``last_us`` (None: the first of the session): "new",
    "resend" (the same time again), "restart" (the plant's restart at :data:`RESTART_TIME_US`)
    or "bad" (behind, other than a restart, or more than :data:`MAX_SAMPLE_STEP_US` ahead)."""
    if last_us is None:
        return "new"
    if t_us == last_us:
        return "resend"
    if t_us > last_us:
        return "new" if t_us - last_us <= MAX_SAMPLE_STEP_US else "bad"
    return "restart" if t_us == RESTART_TIME_US else "bad"


def fix_ok(t: tuple) -> bool:
    """VISION_POSITION_ESTIMATE payload tuple: x, y, z finite; variances (0, 6, 11 of the
    covariance) finite and not negative."""
    s = t[1] + t[2] + t[3] + t[7] + t[13] + t[18]
    return s - s == 0.0 and t[7] >= 0.0 and t[13] >= 0.0 and t[18] >= 0.0


def truth_ok(t: tuple) -> bool:
    """HIL_STATE_QUATERNION payload tuple: quaternion and body rates finite."""
    s = t[1] + t[2] + t[3] + t[4] + t[5] + t[6] + t[7]
    return s - s == 0.0


def gps_ok(msg) -> bool:
    """HIL_GPS: latitude and longitude on the Earth."""
    return -_DEGE7_LAT <= msg.lat <= _DEGE7_LAT and -_DEGE7_LON <= msg.lon <= _DEGE7_LON


def odometry_ok(msg) -> bool:
    """ODOMETRY (precise truth): position, velocity, quaternion and body rates finite."""
    s = (msg.x + msg.y + msg.z + msg.vx + msg.vy + msg.vz + sum(msg.q) + msg.rollspeed + msg.pitchspeed
         + msg.yawspeed)
    return s - s == 0.0


def esc_ok(t: tuple) -> bool:
    """ESC_STATUS payload tuple (time_usec, rpm[4], voltage[4], current[4], index): index 0, rpm
    within ±MAX_RPM (voltage and current are not used)."""
    return t[13] == 0 and all(-MAX_RPM <= v <= MAX_RPM for v in t[1:5])


def servo_ok(t: tuple) -> bool:
    """ACTUATOR_OUTPUT_STATUS payload tuple (time_usec, active, actuator[32]): outputs 0 and 1
    active, their values finite angles within ±π [rad]; the pitch outputs 2-4, when active, too."""
    if not (t[1] & 0b11 == 0b11 and -_PI <= t[2] <= _PI and -_PI <= t[3] <= _PI):
        return False
    if t[1] & 0b11100 == 0b11100:
        return -_PI <= t[4] <= _PI and -_PI <= t[5] <= _PI and -_PI <= t[6] <= _PI
    return True
