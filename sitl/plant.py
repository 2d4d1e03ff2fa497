"""The plant: airframe + dynamics + actuators + ground + wind + sensors, one link step at a time.

design.md §3 (physics) and §6.1 (lockstep). :class:`Plant` is pure simulation: no sockets, no
clocks. One :meth:`Plant.step` advances exactly one link step (``1 / link.imu_rate_hz``; 10 ms
and 10 physics substeps at the defaults) with the actuator command held, and returns the
:class:`SensorFrame` stamped with the new simulation time. Time is integer microseconds and
advances by exactly ``step_us`` per step.

Per step: the wind model is asked once, at the start of the step, for the body force and
the wind velocity (zero-order hold over the substeps). That needs only the state and time at
the start of the step, not the command, so :meth:`Plant.prepare` may ask it early (the link
does, while it waits for the autopilot's answer: off the lockstep path); :meth:`step` asks it
if nobody did, so the wind sees the same calls either way. The command becomes actuator targets
(:func:`sitl.actuators.command_targets`); :class:`sitl.dynamics.Dynamics` advances the body and
the actuators; the sensors measure the truth and the specific force at the new time. Injected
failures (:attr:`Plant.faults`, :mod:`sitl.faults`, design.md §3.9) change the actuator targets
and the sensor samples; None (the default) changes nothing.

Determinism: the wind and the sensors each get one child of ``SeedSequence(seed).spawn(2)``;
the kernel is compiled without fastmath, so the same seed and command stream give the same
truth bit for bit. :meth:`frame` is cached per time stamp, so asking twice does not draw
noise twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, Airframe, ConfigError
from autopilot.model.datatypes import ActuatorCommand, ActuatorState, SensorFrame, TruthState
from autopilot.model.frames import quat_from_euler, quat_to_R
from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config
from sitl.actuator_sensors import ActuatorSensorParams, ActuatorSensors
from sitl.actuators import array_to_state, command_targets, state_to_array
from sitl.dynamics import N_STATE, Dynamics
from sitl.faults import FaultSet, FaultSpec
from sitl.ground import GroundParams, rest_height
from sitl.sensors import SensorSamples, make_sensors
from sitl.trim import Trim, solve_trim
from sitl.wind import WindModel, make_wind

__all__ = ["SensorModel", "PlantState", "Plant"]

US_PER_S = 1_000_000
#: design.md §3.4: a fixed-step physics rate of at least 1 kHz, whatever the sensor and link rates.
MIN_PHYSICS_RATE_HZ = 1000


class SensorModel(Protocol):
    """The plant's sensors (design.md §3.6): :class:`sitl.sensors.SensorSuite` or a test stub."""

    def measure(self, time_us: int, truth: TruthState, specific_force_B: np.ndarray) -> SensorSamples:
        """Samples due at ``time_us`` (``None`` where a sensor has no sample at this time)."""
        ...


@dataclass(frozen=True)
class PlantState:
    """A full plant state: rigid body (W/B frames, SI) and actuators."""

    pos_W: np.ndarray
    vel_W: np.ndarray
    q_WB: np.ndarray
    omega_B: np.ndarray
    actuators: ActuatorState


def _int_setting(cfg: dict, section: str, key: str) -> int:
    try:
        v = cfg[section][key]
    except KeyError as exc:
        raise ConfigError(f"sim config: missing {section}.{key}") from exc
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0 or float(v) != int(v):
        raise ConfigError(f"sim config: {section}.{key} must be a positive integer, got {v!r}")
    return int(v)


class Plant:
    """The simulated Navig8 (module docstring).

    Parameters
    ----------
    airframe : vehicle constants.
    sim_cfg : ``load_sim_config(...)`` output; uses ``physics``, ``ground``, ``initial``, ``link``.
    wind : a :class:`sitl.wind.WindModel` (asked once per link step).
    sensors : a :class:`SensorModel`.
    backend : dynamics backend (``"numba"``; ``"python"`` / ``"reference"`` for tests and benchmarks).
    actuator_sensors : the ESC and servo telemetry (:class:`sitl.actuator_sensors.ActuatorSensors`;
        default: noiseless, every step).
    """

    def __init__(self, airframe: Airframe, sim_cfg: dict, wind: WindModel, sensors: SensorModel,
                 backend: str = "numba", actuator_sensors: ActuatorSensors | None = None):
        rate_hz = _int_setting(sim_cfg, "physics", "rate_hz")
        imu_hz = _int_setting(sim_cfg, "link", "imu_rate_hz")
        integrator = sim_cfg["physics"].get("integrator", "rk4")
        if integrator != "rk4":
            raise ConfigError(f"sim config: physics.integrator {integrator!r} is not available (rk4)")
        if rate_hz < MIN_PHYSICS_RATE_HZ:
            raise ConfigError(f"sim config: physics.rate_hz ({rate_hz}) must be at least "
                              f"{MIN_PHYSICS_RATE_HZ} (design.md §3.4)")
        if rate_hz % imu_hz or US_PER_S % imu_hz:
            raise ConfigError(f"sim config: physics.rate_hz ({rate_hz}) must be a multiple of "
                              f"link.imu_rate_hz ({imu_hz}), and 1e6 / imu_rate_hz an integer number of µs")
        self.airframe = airframe
        self.ground = GroundParams.from_section(sim_cfg["ground"])
        self.initial_height = float(sim_cfg.get("initial", {}).get("height", 0.0))
        self.dynamics = Dynamics(airframe, self.ground, rate_hz, backend=backend)
        self.n_substeps = rate_hz // imu_hz
        self.step_us = US_PER_S // imu_hz
        self.wind = wind
        self.sensors = sensors
        self.actuator_sensors = (ActuatorSensors(ActuatorSensorParams(), 0, noiseless=True)
                                 if actuator_sensors is None else actuator_sensors)
        self._x = np.zeros(N_STATE)
        self._act = np.zeros(8)
        #: injected failures (:class:`sitl.faults.FaultSet`, design.md §3.9); None: none
        self.faults: FaultSet | None = None
        self.seed = 0  # the seed it was built with (the failures' draws, from_sim sets it)
        self.reset()

    @classmethod
    def from_config(cls, airframe_path=DEFAULT_AIRFRAME_PATH, sim_path=DEFAULT_SIM_PATH,
                    wind_name: str | None = None, seed: int = 0, backend: str = "numba") -> Plant:
        """Build from the YAML files, with ``sitl.wind.make_wind`` and ``sitl.sensors.make_sensors``.

        ``wind_name`` None takes ``wind.model`` from the sim config. The wind and the sensors
        get the children of ``numpy.random.SeedSequence(seed).spawn(2)``.
        """
        return cls.from_sim(Airframe.from_yaml(airframe_path), load_sim_config(sim_path), wind_name, seed,
                            backend=backend)

    @classmethod
    def from_sim(cls, af: Airframe, cfg: dict, wind_name: str | None = None, seed: int = 0,
                 backend: str = "numba") -> Plant:
        """Like :meth:`from_config`, from an airframe and an already loaded (maybe edited) sim config."""
        name = cfg.get("wind", {}).get("model", "none") if wind_name is None else wind_name
        wind_seed, sensor_seed = np.random.SeedSequence(seed).spawn(2)
        wind = make_wind(name, cfg.get("wind", {}), wind_seed)
        sensors = make_sensors(cfg.get("sensors", {}), cfg.get("home", {}), sensor_seed)
        act_params = ActuatorSensorParams.from_section(cfg.get("actuator_sensors", {}))
        act_sensors = ActuatorSensors(act_params, seed,
                                      noiseless=bool(cfg.get("sensors", {}).get("noiseless", False)))
        plant = cls(af, cfg, wind, sensors, backend=backend, actuator_sensors=act_sensors)
        plant.seed = int(seed)
        return plant

    # --- state --------------------------------------------------------------------------------
    def resting_state(self) -> PlantState:
        """Level, at rest, rotors stopped: on the ground (or at ``initial.height`` if > 0)."""
        z = self.initial_height
        if z <= 0.0 and self.ground.enabled:
            z = rest_height(self.ground, self.airframe.mass * self.airframe.gravity)
        return PlantState(np.array([0.0, 0.0, z]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3),
                          ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0))

    def hover_trim(self, theta: float = 0.0, psi: float = 0.0) -> Trim:
        """The full-plant trim at pitch ``theta`` and yaw ``psi`` [rad] (:func:`sitl.trim.solve_trim`)."""
        return solve_trim(self.airframe, theta, psi)

    def hover_trim_state(self, pos_W, theta: float = 0.0, psi: float = 0.0) -> PlantState:
        """At rest at ``pos_W`` [m] in the full-plant trim; hold it with ``hover_trim(...).command``."""
        tr = self.hover_trim(theta, psi)
        return PlantState(np.array(pos_W, dtype=float), np.zeros(3), quat_from_euler(tr.phi, theta, psi),
                          np.zeros(3), tr.actuators)

    def reset(self, state0: PlantState | None = None, time_us: int = 0) -> None:
        """Start over at ``state0`` (default :meth:`resting_state`) and ``time_us``."""
        s = self.resting_state() if state0 is None else state0
        q = np.asarray(s.q_WB, dtype=float)
        self._x[:] = np.concatenate([np.asarray(s.pos_W, float), np.asarray(s.vel_W, float),
                                     q / np.linalg.norm(q), np.asarray(s.omega_B, float)])
        self._act[:] = state_to_array(s.actuators)
        self._time_us = int(time_us)
        self._wind_force_B = np.zeros(3)
        self._wind_vel_W = np.zeros(3)
        self._next_wind: tuple[np.ndarray, np.ndarray] | None = None  # prepare(): (force_B, wind_W)
        dx, sf = self.dynamics.derivatives(self._x, self._act, self._wind_force_B)
        self._sf = sf.copy()
        self._acc = dx[3:6].copy()
        self._frame: SensorFrame | None = None

    def inject_fault(self, spec: FaultSpec) -> None:
        """Add a failure now or later (``spec.t_s`` on the clock of :attr:`faults`, design.md §3.9)."""
        if self.faults is None:
            self.faults = FaultSet((), self.seed)
        self.faults.inject(spec)

    # --- stepping -----------------------------------------------------------------------------
    def prepare(self) -> None:
        """Ask the wind model for the coming step now (module docstring); once per time stamp.

        Idempotent until the next :meth:`step` or :meth:`reset`. A reset after it does not undo
        the wind model's update (the models carry on after a jump back in time, as always)."""
        if self._next_wind is not None:  # already asked at this time (step and reset clear it)
            return
        x = self._x.copy()  # the wind gets views into this private copy
        R = quat_to_R(x[6:10].tolist())  # floats: the same products, without numpy scalars
        force_B, wind_vel_W = self.wind.update(self._time_us / US_PER_S, x[0:3], x[3:6], R)
        self._next_wind = (np.array(force_B, dtype=float), np.array(wind_vel_W, dtype=float))

    def step(self, cmd: ActuatorCommand) -> SensorFrame:
        """Advance exactly one link step with ``cmd`` held; return the frame at the new time."""
        self.prepare()
        self._wind_force_B, self._wind_vel_W = self._next_wind
        self._next_wind = None
        target = command_targets(cmd, self.dynamics.actuator_params, self._act)
        if self.faults:
            self.faults.actuator_targets(self._time_us, target, self._act, self.dynamics.actuator_params,
                                         self.step_us / US_PER_S)
        self._sf, self._acc = self.dynamics.advance(self._x, self._act, target, self._wind_force_B,
                                                    self.n_substeps)
        self._time_us += self.step_us
        self._frame = None
        return self.frame()

    def frame(self) -> SensorFrame:
        """The sensor frame at the current time (measured once per time stamp, then cached)."""
        if self._frame is None or self._frame.time_us != self._time_us:
            truth = self.truth
            imu, mag, baro, fix, gps = self.sensors.measure(self._time_us, truth, self._sf.copy())
            if self.faults:
                imu, mag, baro, fix, gps = self.faults.sensors(self._time_us, imu, mag, baro, fix, gps)
            act = self.actuator_sensors.measure(self._time_us, self.actuator_state)
            self._frame = SensorFrame(self._time_us, imu, mag, baro, fix, gps, truth, act)
        return self._frame

    # --- read-outs ----------------------------------------------------------------------------
    @property
    def time_us(self) -> int:
        """Simulation time [µs]."""
        return self._time_us

    @property
    def dt_s(self) -> float:
        """Link step [s]."""
        return self.step_us / US_PER_S

    @property
    def truth(self) -> TruthState:
        """Ground truth now (quaternion with w >= 0)."""
        x = self._x.copy()  # one copy; the views below into it are never written
        q = x[6:10]
        if q[0] < 0:
            q = -q
        return TruthState(self._time_us, x[0:3], x[3:6], q, x[10:13], self._acc.copy())

    @property
    def state(self) -> PlantState:
        """The full state now (feed it back to :meth:`reset` to resume)."""
        return PlantState(self._x[0:3].copy(), self._x[3:6].copy(), self._x[6:10].copy(),
                          self._x[10:13].copy(), self.actuator_state)

    @property
    def actuator_state(self) -> ActuatorState:
        """Rotor speeds [rad/s] (tail signed), tilts [rad] and blade-pitch offsets [rad] now."""
        return array_to_state(self._act)

    @property
    def specific_force_B(self) -> np.ndarray:
        """True specific force in B [m/s²], the last step's mean (accelerometer truth; (0, 0, +g) at rest)."""
        return self._sf.copy()

    @property
    def wind_force_B(self) -> np.ndarray:
        """Wind force applied over the last step [N], B frame."""
        return self._wind_force_B.copy()

    @property
    def wind_velocity_W(self) -> np.ndarray:
        """Wind velocity of the last step [m/s], W frame."""
        return self._wind_vel_W.copy()
