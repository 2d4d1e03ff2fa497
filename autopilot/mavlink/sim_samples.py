"""What the autopilot accepts from the plant as a sample (design.md §6.1, §6.3 "Hostile input").

Pure checks on the raw payload tuples of :class:`autopilot.mavlink.framing.WireParser` (the
fields in wire order, arrays flattened) and on the pymavlink HIL_GPS / ODOMETRY objects; the
simulator link (:mod:`autopilot.mavlink.simlink`) drops what fails them and counts it:

* HIL_SENSOR: accelerometer and gyro finite (always decoded), the magnetometer when its
  ``fields_updated`` bits are set, ``abs_pressure`` and ``pressure_alt`` when the baro bits are.
* the step's time (:func:`step_ok`): the plant steps one IMU period (10 ms) at a time and
  re-sends repeat the time; a sample more than :data:`MAX_SAMPLE_STEP_US` ahead of the last one
  is refused, and so is one behind it, except the plant's own restart, which rebuilds from
  ``t = 0`` (``sitl --on-reconnect reset``; a new plant process also starts at 0).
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

from autopilot.mavlink.hil_codec import FIELDS_BARO, FIELDS_MAG

__all__ = ["MAX_SAMPLE_STEP_US", "RESTART_TIME_US", "sensor_ok", "step_ok", "fix_ok", "truth_ok",
           "gps_ok", "odometry_ok", "esc_ok", "servo_ok", "MAX_RPM"]

#: Largest forward step between two samples [µs]: 0.5 s, 50 IMU periods at 100 Hz (a plant at an
#: IMU rate down to 2 Hz still steps within it; vehicle time + 1e9 µs does not).
MAX_SAMPLE_STEP_US = 500_000
#: The time of the first sample after the plant's restart [µs] (sitl.link: the plant rebuilt).
RESTART_TIME_US = 0
#: Largest rotor speed an ESC_STATUS may report [rpm] (10x the Navig8's main-rotor limit).
MAX_RPM = 700_000
_PI = 3.141592653589793
_DEGE7_LAT = 900_000_000
_DEGE7_LON = 1_800_000_000


def sensor_ok(t: tuple) -> bool:
    """HIL_SENSOR payload tuple: the fields the decoder uses are finite."""
    s = t[1] + t[2] + t[3] + t[4] + t[5] + t[6]
    if s - s != 0.0:
        return False
    f = t[14]
    if f & FIELDS_MAG == FIELDS_MAG:
        s = t[7] + t[8] + t[9]
        if s - s != 0.0:
            return False
    if f & FIELDS_BARO == FIELDS_BARO:
        s = t[10] + t[12]
        if s - s != 0.0:
            return False
    return True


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
