"""Typed values that cross module and process boundaries (STYLE habit 3).

Everything here is in the paper frames (world W z-up, body B forward-left-up, design.md §2)
and SI units. The MAVLink boundary (``autopilot.mavlink.simlink`` on one side,
``sitl.link`` on the other) converts to and from NED/FRD with :mod:`autopilot.model.frames`;
nothing else does. Time is simulation time in integer microseconds (``time_us``), taken
from the sensor stamps, never the wall clock.

Arrays are float64 numpy arrays of shape (3,) (or (4,) for quaternions, scalar first),
treated as read-only by convention, as the values themselves are (plain slotted dataclasses:
frozen ones cost 1.2 µs more per construction; docs/decisions.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "ImuSample",
    "MagSample",
    "BaroSample",
    "PositionFix",
    "GpsFix",
    "TruthState",
    "SensorFrame",
    "ActuatorCommand",
    "ActuatorState",
    "NavState",
    "Reference",
]


@dataclass(slots=True)
class ImuSample:
    """One IMU sample, measured at ``time_us``.

    gyro_B : body rates + bias + noise [rad/s], B frame.
    accel_B : specific force (a - g) + bias + noise [m/s²], B frame; at rest level it is
        (0, 0, +g) in B, i.e. (0, 0, -g) FRD.
    """

    time_us: int
    gyro_B: np.ndarray
    accel_B: np.ndarray


@dataclass(slots=True)
class MagSample:
    """Magnetic field in B [gauss] at ``time_us``."""

    time_us: int
    field_B: np.ndarray


@dataclass(slots=True)
class BaroSample:
    """Barometric altitude above the home/ground datum [m] (W z, up) and pressure [hPa]."""

    time_us: int
    alt_m: float
    pressure_hpa: float


@dataclass(slots=True)
class PositionFix:
    """Position fix (motion capture / vision), W frame [m].

    ``time_us`` is when it was measured (it arrives ``latency`` later): fuse it against
    the state buffered at that time (design.md §5). ``var_m2`` is the per-axis variance [m²].
    ``reset_counter`` is the source's (VISION_POSITION_ESTIMATE.reset_counter): a source that
    re-localises, and so moves its frame, increments it (design.md §5.3).
    """

    time_us: int
    pos_W: np.ndarray
    var_m2: np.ndarray
    reset_counter: int = 0


@dataclass(slots=True)
class GpsFix:
    """GPS fix: geodetic position and NED-free local velocity (W frame)."""

    time_us: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_W: np.ndarray
    eph_m: float
    epv_m: float


@dataclass(slots=True)
class TruthState:
    """Ground truth of the plant, for logging and scoring only (never for control, except
    in the explicitly named truth-state feedback mode)."""

    time_us: int
    pos_W: np.ndarray
    vel_W: np.ndarray
    q_WB: np.ndarray
    omega_B: np.ndarray
    accel_W: np.ndarray  # inertial acceleration (not specific force)


@dataclass(slots=True)
class ActuatorSample:
    """What the ESCs and tilt servos report at ``time_us`` (design.md §6.1: ESC_STATUS and
    ACTUATOR_OUTPUT_STATUS): rotor speeds [rad/s] (tail signed), tilts [rad] and blade-pitch
    offsets [rad]."""

    time_us: int
    state: ActuatorState


@dataclass(slots=True)
class SensorFrame:
    """Everything the plant emits for one lockstep step. HIL_SENSOR (the ``imu`` plus
    ``mag``/``baro`` when updated) is the step trigger; the others are optional."""

    time_us: int
    imu: ImuSample
    mag: MagSample | None
    baro: BaroSample | None
    fix: PositionFix | None
    gps: GpsFix | None
    truth: TruthState
    actuators: ActuatorSample | None = None


@dataclass(slots=True)
class ActuatorCommand:
    """Normalised actuator command, exactly the HIL_ACTUATOR_CONTROLS channel map (§6.1).

    w1, w3 : main rotor speed / omega_main_max, in [0, 1] (left, right).
    tail : signed tail command s in [-1, 1]; T2 = k_T2 s|s| omega_tail_max².
    a1, a3 : tilt / tilt_max, in [-1, 1] (positive tilts thrust forward).
    armed : when False the plant spins the rotors down.
    time_us : the HIL_SENSOR time this command answers.
    b1, b2, b3 : blade-pitch offset commands δβ_i / Δβ_i in [-1, 1] (left main, tail, right main;
        0 = the nominal pitch β0, the paper's blade; design.md §3.8).
    """

    time_us: int
    w1: float
    tail: float
    w3: float
    a1: float
    a3: float
    armed: bool
    b1: float = 0.0
    b2: float = 0.0
    b3: float = 0.0

    def as_array(self) -> np.ndarray:
        """The eight channels (w1, tail, w3, a1, a3, b1, b2, b3)."""
        return np.array([self.w1, self.tail, self.w3, self.a1, self.a3, self.b1, self.b2, self.b3])


@dataclass(slots=True)
class ActuatorState:
    """Physical actuator state: rotor speeds [rad/s] (tail signed: the sign of s), tilts [rad]
    and the blade pitches as offsets from their nominal pitch, δβ_i = β_i − β0_i [rad] (0: the
    paper's fixed blade; design.md §3.8)."""

    omega1: float
    omega2: float
    omega3: float
    alpha1: float
    alpha3: float
    dbeta1: float = 0.0
    dbeta2: float = 0.0
    dbeta3: float = 0.0


@dataclass(slots=True)
class NavState:
    """The estimator's output, the outer loops' feedback (W/B frames, SI).

    omega_B is the bias-corrected body rate; accel_W the inertial acceleration estimate
    (bias-corrected specific force rotated to W plus gravity). euler = (phi, theta, psi),
    ZYX, derived from q_WB.
    """

    time_us: int
    pos_W: np.ndarray
    vel_W: np.ndarray
    q_WB: np.ndarray
    euler: tuple[float, float, float]
    omega_B: np.ndarray
    accel_W: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray


@dataclass(slots=True)
class Reference:
    """What the outer loops track at one instant (design.md §4): the position with its first
    two derivatives (W frame) and the commanded pitch and yaw with theirs. Roll is not
    commanded: the lateral loop makes phi_d (§4.4)."""

    pos_W: np.ndarray
    vel_W: np.ndarray
    acc_W: np.ndarray
    theta: float = 0.0
    theta_dot: float = 0.0
    theta_ddot: float = 0.0
    psi: float = 0.0
    psi_dot: float = 0.0
    psi_ddot: float = 0.0
