"""Failures injected into the plant: actuators and sensors that fail on purpose (design.md §3.9).

A failure is physical, so it lives in the plant: the autopilot only sees what a real vehicle
would (a rotor that no longer follows its command, a sensor that reads nothing or nonsense) and
must find it out itself. Specs are named after MAVLink's FAILURE_UNIT and FAILURE_TYPE (the
``failure`` command of PX4, MAV_CMD_INJECT_FAILURE)::

    UNIT[:INSTANCE]=TYPE@T          e.g.  motor:2=stuck@60   mag=garbage@30   vio=off@45.5

Units and instances: ``motor`` 1 left main, 2 tail, 3 right main (the paper's numbering);
``servo`` 1, 3 (the left and right tilts); ``blade`` 1-3 (the blade pitches, numbered as the
rotors; refused for a caller that says the airframe has none); ``gyro``, ``accel``, ``mag``,
``baro``, ``vio`` (the position fix), ``gps`` (instance 1). An omitted instance, or 0
(MAVLink's "all"), is every instance of the unit. T is the simulated time [s] of the clock
the flight is recorded on (the plant's clock over UDP; the path's clock in process).

What each type does (:data:`SUPPORTED` lists the pairs with a meaning; any other is refused):

* actuators: ``off`` the motor is unpowered (rotor target 0: it spins down with its time
  constant); ``stuck`` the rotor speed or the tilt stays at its value at T whatever is
  commanded; ``slow`` it responds with a time constant :data:`SLOW_FACTOR` times the model's
  (the rate limits unchanged); ``wrong`` it settles at a value other than commanded (a rotor at
  :data:`WRONG_SPEED` of its commanded speed, a tilt or pitch :data:`WRONG_OFFSET` off its
  command); ``delayed`` its commands are applied :data:`DELAY_S` late. The ESC and servo
  telemetry report the true value in every case.
* sensors: ``off`` no more samples (a gyro or accelerometer that is off reads NaN, so the IMU
  sample is dropped as it is on a real bus); ``stuck`` every sample repeats the last value
  before T (with a fresh time stamp); ``garbage`` uniform noise over the sensor's range
  (:data:`GARBAGE_RANGE`); ``intermittent`` each sample lost with probability 1/2; ``wrong``
  plausible but wrong (:data:`WRONG_SENSOR`: a gyro or accelerometer bias step, the magnetic
  field rotated about the body z axis, an altitude or fix offset); ``slow`` only one sample in
  :data:`SLOW_DIVISOR` (a gyro or accelerometer reads NaN in between, dropped); ``delayed``
  every sample delivered :data:`DELAY_S` late, stamped with its true measurement time (the
  magnetometer, barometer, fix and GPS; the IMU's sample is the lockstep's tick, so it has no
  ``delayed``).

Determinism: the random draws (garbage, intermittent) come from their own generator,
``SeedSequence(seed, spawn_key=(3,))``, created only when a spec needs one, so a flight without
faults, or with only deterministic ones, draws exactly the same noise as before.

Pure: no clock, no I/O; :class:`FaultSet` is the small state object the plant steps.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from autopilot.model.airframe import ConfigError
from autopilot.model.failures import (
    ACTUATOR_UNITS,
    SENSOR_UNITS,
    SUPPORTED,
    TYPES,
    UNITS,
    type_of_mav,
    unit_of_mav,
)

__all__ = ["FaultSpec", "FaultSet", "parse_fault", "parse_faults", "specs_from_mavlink", "check_fault",
           "UNITS", "TYPES", "SUPPORTED", "GARBAGE_RANGE", "ACTUATOR_UNITS", "SENSOR_UNITS",
           "SLOW_FACTOR", "SLOW_DIVISOR", "WRONG_SPEED", "WRONG_OFFSET", "WRONG_SENSOR", "DELAY_S"]

#: Half-range of a garbage reading per sensor (SI, paper frames): gyro rad/s, accel m/s², mag
#: gauss, baro m, vio and gps m (about the true value for baro, vio, gps: a wild reading).
GARBAGE_RANGE = {"gyro": 10.0, "accel": 50.0, "mag": 1.0, "baro": 100.0, "vio": 100.0, "gps": 100.0}
#: a slow actuator's time constant as a multiple of the model's [-]
SLOW_FACTOR = 10.0
#: a slow sensor delivers one sample in this many [-]
SLOW_DIVISOR = 5
#: a wrong rotor settles at this fraction of its commanded speed [-]
WRONG_SPEED = 0.9
#: a wrong tilt (servo) or blade pitch settles this far from its command [rad]
WRONG_OFFSET = {"servo": 0.05, "blade": 0.02}
#: what a wrong sensor adds (SI, paper frames): gyro bias rad/s, accelerometer bias m/s², the
#: magnetometer's rotation about body z [rad], the barometer's altitude offset [m], the fix's
#: and the GPS's position offset [m, W]
WRONG_SENSOR = {"gyro": (0.05, -0.05, 0.05), "accel": (0.5, -0.5, 0.5), "mag": math.radians(30.0),
                "baro": 5.0, "vio": (1.0, 0.0, 0.0), "gps": (20.0, 0.0, 0.0)}
#: how late a delayed actuator applies its commands and a delayed sensor delivers its samples [s]
DELAY_S = 0.1
#: actuator state index of each actuator instance: (ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)
_ACT_INDEX = {("motor", 1): 0, ("motor", 2): 1, ("motor", 3): 2, ("servo", 1): 3, ("servo", 3): 4,
              ("blade", 1): 5, ("blade", 2): 6, ("blade", 3): 7}


@dataclass(frozen=True)
class FaultSpec:
    """One failure: ``unit`` (:data:`UNITS`), ``instance`` (1-based, one of the unit's), ``type``
    (:data:`SUPPORTED`), ``t_s`` when it starts [s, simulated]."""

    unit: str
    instance: int
    type: str
    t_s: float

    def __str__(self) -> str:
        return f"{self.unit}:{self.instance}={self.type}@{self.t_s:g}"

    def as_dict(self) -> dict:
        return {"unit": self.unit, "instance": self.instance, "type": self.type, "t_s": self.t_s}


def check_fault(unit: str, instance: int, ftype: str, t_s: float, blades: bool = True) -> list[FaultSpec]:
    """The specs of one failure, checked (instance 0: every instance of the unit). Raises
    :class:`ConfigError` (one line) for an unknown unit or type, an instance out of range, a type
    with no meaning for the unit, a time that is negative or not finite, or blade pitch on an
    airframe without variable-pitch blades (``blades`` False)."""
    if unit not in UNITS:
        raise ConfigError(f"fault: unknown unit {unit!r} (one of {', '.join(UNITS)})")
    if ftype not in TYPES or ftype == "ok":
        raise ConfigError(f"fault: unknown type {ftype!r} (one of {', '.join(TYPES[1:])})")
    if ftype not in SUPPORTED[unit]:
        raise ConfigError(f"fault: type {ftype!r} has no meaning for unit {unit!r} "
                          f"(it supports {', '.join(sorted(SUPPORTED[unit]))})")
    bad = isinstance(instance, bool) or not isinstance(instance, int)
    if bad or (instance and instance not in UNITS[unit]):
        raise ConfigError(f"fault: {unit} instance {instance!r} out of range "
                          f"({', '.join(map(str, UNITS[unit]))}, or 0 for all)")
    if not (isinstance(t_s, (int, float)) and math.isfinite(t_s) and t_s >= 0.0):
        raise ConfigError(f"fault: time {t_s!r} must be finite and not negative [s]")
    if unit == "blade" and not blades:
        raise ConfigError("fault: unit 'blade' needs an airframe with variable-pitch blades")
    inst = UNITS[unit] if instance == 0 else (instance,)
    return [FaultSpec(unit, i, ftype, float(t_s)) for i in inst]


def parse_fault(text: str, blades: bool = True) -> list[FaultSpec]:
    """``UNIT[:INSTANCE]=TYPE@T`` -> the specs it names (module docstring); ConfigError if it
    means nothing (:func:`check_fault`)."""
    s = str(text).strip()
    head, eq, rest = s.partition("=")
    kind, at, when = rest.partition("@")
    if not eq or not at or not head or not kind or not when:
        raise ConfigError(f"fault {s!r}: expected UNIT[:INSTANCE]=TYPE@T, e.g. motor:2=stuck@60")
    unit, colon, inst = head.strip().lower().partition(":")
    try:
        instance = int(inst) if colon else 0
    except ValueError:
        raise ConfigError(f"fault {s!r}: instance {inst!r} is not an integer") from None
    try:
        t_s = float(when)
    except ValueError:
        raise ConfigError(f"fault {s!r}: time {when!r} is not a number [s]") from None
    try:
        return check_fault(unit, instance, kind.strip().lower(), t_s, blades)
    except ConfigError as exc:
        raise ConfigError(f"{exc} in {s!r}") from None


def specs_from_mavlink(unit_value: float, type_value: float, instance_value: float, t_s: float,
                       blades: bool = True) -> list[FaultSpec]:
    """The specs of a MAV_CMD_INJECT_FAILURE (param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3
    instance, 0 for all) starting at ``t_s``; ConfigError for a value that is not an integer of
    the enums, a unit this vehicle lacks or a pair with no meaning (:func:`check_fault`)."""
    vals = []
    for name, v in (("unit", unit_value), ("type", type_value), ("instance", instance_value)):
        f = float(v)
        if not (math.isfinite(f) and f == int(f) and 0 <= f <= 255):
            raise ConfigError(f"fault: {name} {v!r} is not a small non-negative integer")
        vals.append(int(f))
    unit, ftype = unit_of_mav(vals[0]), type_of_mav(vals[1])
    if unit is None:
        raise ConfigError(f"fault: FAILURE_UNIT {vals[0]} is not a unit of this vehicle")
    if ftype is None:
        raise ConfigError(f"fault: FAILURE_TYPE {vals[1]} is out of the enum")
    return check_fault(unit, vals[2], ftype, t_s, blades)


def parse_faults(texts, blades: bool = True) -> list[FaultSpec]:
    """Every ``--fault`` spec, in order (:func:`parse_fault`)."""
    out: list[FaultSpec] = []
    for t in texts:
        out += parse_fault(t, blades)
    return out


class FaultSet:
    """The failures of one plant, stepped with it (pure state: no clock, no I/O).

    Parameters
    ----------
    specs : the failures (:func:`parse_faults`); more may come later (:meth:`inject`).
    seed : the plant's seed (the random draws use ``SeedSequence(seed, spawn_key=(3,))``).
    t0_us : the plant time [µs] that a spec's ``t_s`` counts from (the path's start in process).
    """

    def __init__(self, specs=(), seed: int = 0, t0_us: int = 0):
        self.specs: list[FaultSpec] = []
        self._seed = int(seed)
        self._rng: np.random.Generator | None = None
        self.t0_us = int(t0_us)
        self._stuck_act: dict[int, float] = {}
        self._last: dict[str, object] = {}     # the last sample of each sensor before it failed
        self._count: dict[str, int] = {}       # samples of each slow sensor since it failed
        self._late: dict[str, deque] = {}      # (release time, sample) of each delayed sensor
        self._late_cmd: dict[int, deque] = {}  # the targets of each delayed actuator
        self.started: list[FaultSpec] = []     # the failures that have started, in order
        for s in specs:
            self.inject(s)

    def inject(self, spec: FaultSpec) -> None:
        """Add a failure (from the command line, or the simulator link at run time)."""
        self.specs.append(spec)
        if spec.type in ("garbage", "intermittent") and self._rng is None:
            self._rng = np.random.default_rng(np.random.SeedSequence(self._seed, spawn_key=(3,)))

    def __bool__(self) -> bool:
        return bool(self.specs)

    def _active(self, t_us: int) -> list[FaultSpec]:
        t = (t_us - self.t0_us) * 1e-6
        out = []
        for s in self.specs:
            if t >= s.t_s - 1e-9:
                out.append(s)
                if s not in self.started:
                    self.started.append(s)
        return out

    # --- actuators ------------------------------------------------------------------------
    def actuator_targets(self, t_us: int, target: np.ndarray, act: np.ndarray, params=None,
                         dt_s: float = 0.01) -> None:
        """Apply the actuator failures active at ``t_us`` (the step's start) to the physical
        ``target`` (8,), in place; ``act`` (8,) is the actuator state now (a stuck actuator
        keeps its value at the failure's start). ``params`` (:class:`sitl.actuators.
        ActuatorParams`) and ``dt_s`` (the link step held) are needed by ``slow``, ``wrong`` and
        ``delayed``.

        slow: the first-order step over ``dt_s`` toward the command c with the time constant
        k τ is the model's step toward T = a + (c − a) (1 − e^(−dt/kτ)) / (1 − e^(−dt/τ)), exact
        for a rotor and for a servo within its rate limit. delayed: the target of
        round(DELAY_S / dt_s) steps before (until then it holds
        its value at T)."""
        for s in self._active(t_us):
            i = _ACT_INDEX.get((s.unit, s.instance))
            if i is None:
                continue
            if s.type == "off" and s.unit == "motor":
                target[i] = 0.0
            elif s.type == "stuck":
                target[i] = self._stuck_act.setdefault(i, float(act[i]))
            elif params is None:
                continue
            elif s.type == "delayed":
                q = self._late_cmd.get(i)
                if q is None:   # until the first late command arrives it holds where it is
                    q = self._late_cmd[i] = deque([float(act[i])] * max(1, round(DELAY_S / dt_s)))
                q.append(float(target[i]))
                target[i] = q.popleft()
            elif s.type == "slow":
                tau = params.motor_tau if i < 3 else params.servo_tau if i < 5 else params.pitch_tau
                g = (1.0 - math.exp(-dt_s / (SLOW_FACTOR * tau))) / (1.0 - math.exp(-dt_s / tau))
                target[i] = float(act[i]) + (float(target[i]) - float(act[i])) * g
            elif s.type == "wrong":
                if i < 3:
                    target[i] = float(target[i]) * WRONG_SPEED
                elif i < 5:
                    lim = params.tilt_max
                    target[i] = min(lim, max(-lim, float(target[i]) + WRONG_OFFSET["servo"]))
                else:
                    k = i - 5
                    target[i] = min(params.dbeta_hi[k], max(params.dbeta_lo[k],
                                                            float(target[i]) + WRONG_OFFSET["blade"]))

    # --- sensors --------------------------------------------------------------------------
    def sensors(self, t_us: int, imu, mag, baro, fix, gps):
        """The five samples of a step (:data:`sitl.sensors.SensorSamples`) with the sensor failures
        active at ``t_us`` applied (new objects; the inputs are not changed)."""
        active = [s for s in self._active(t_us) if s.unit in SENSOR_UNITS]
        if not active:
            self._remember(imu, mag, baro, fix, gps)
            return imu, mag, baro, fix, gps
        by_unit = {s.unit: s.type for s in active}
        self._remember(imu if "gyro" not in by_unit and "accel" not in by_unit else None,
                       None if "mag" in by_unit else mag, None if "baro" in by_unit else baro,
                       None if "vio" in by_unit else fix, None if "gps" in by_unit else gps)
        mag = self._timing(t_us, "mag", by_unit.get("mag"), mag)
        baro = self._timing(t_us, "baro", by_unit.get("baro"), baro)
        fix = self._timing(t_us, "vio", by_unit.get("vio"), fix)
        gps = self._timing(t_us, "gps", by_unit.get("gps"), gps)
        for unit in ("gyro", "accel"):
            kind = by_unit.get(unit)
            if kind is not None:
                imu = self._imu(imu, unit, kind)
        mag = self._vector(mag, "mag", by_unit.get("mag"), "field_B")
        fix = self._vector(fix, "vio", by_unit.get("vio"), "pos_W")
        kind = by_unit.get("baro")
        if kind is not None and baro is not None:
            baro = self._baro(baro, kind)
        kind = by_unit.get("gps")
        if kind is not None and gps is not None:
            gps = self._gps(gps, kind)
        return imu, mag, baro, fix, gps

    def _remember(self, imu, mag, baro, fix, gps) -> None:
        for key, v in (("imu", imu), ("mag", mag), ("baro", baro), ("vio", fix), ("gps", gps)):
            if v is not None:
                self._last[key] = v

    def _timing(self, t_us: int, unit: str, kind: str | None, sample):
        """slow: every SLOW_DIVISOR-th sample since the failure, the others lost; delayed: each
        sample released DELAY_S after it came, its stamp unchanged (None until one is due)."""
        if kind == "slow" and sample is not None:
            n = self._count.get(unit, 0)
            self._count[unit] = n + 1
            return sample if n % SLOW_DIVISOR == 0 else None
        if kind == "delayed":
            q = self._late.setdefault(unit, deque())
            if sample is not None:
                q.append((t_us + round(DELAY_S * 1e6), sample))
            return q.popleft()[1] if q and q[0][0] <= t_us else None
        return sample

    def _slow_imu(self, unit: str) -> bool:
        """A slow gyro or accelerometer: True for the samples it does not deliver."""
        n = self._count.get(unit, 0)
        self._count[unit] = n + 1
        return n % SLOW_DIVISOR != 0

    def _lost(self) -> bool:
        return bool(self._rng.random() < 0.5)

    def _imu(self, imu, unit: str, kind: str):
        field = "gyro_B" if unit == "gyro" else "accel_B"
        if kind == "off":
            v = np.full(3, np.nan)
        elif kind == "stuck":
            last = self._last.get("imu")
            v = np.array(getattr(last if last is not None else imu, field), dtype=float)
        elif kind == "garbage":
            v = self._rng.uniform(-GARBAGE_RANGE[unit], GARBAGE_RANGE[unit], 3)
        elif kind == "wrong":
            v = np.array(getattr(imu, field), dtype=float) + np.array(WRONG_SENSOR[unit])
        elif kind == "slow":
            v = np.full(3, np.nan) if self._slow_imu(unit) else np.array(getattr(imu, field), dtype=float)
        else:  # intermittent: a lost IMU sample is a NaN sample (the step trigger still comes)
            v = np.full(3, np.nan) if self._lost() else np.array(getattr(imu, field), dtype=float)
        return replace(imu, **{field: v})

    def _vector(self, sample, unit: str, kind: str | None, field: str):
        if kind is None or sample is None:
            return sample
        if kind == "off" or (kind == "intermittent" and self._lost()):
            return None
        if kind == "stuck":
            last = self._last.get(unit)
            return replace(sample, **{field: np.array(getattr(last if last is not None else sample, field))})
        if kind == "garbage":
            r = GARBAGE_RANGE[unit]
            base = 0.0 if unit == "mag" else np.asarray(getattr(sample, field), dtype=float)
            return replace(sample, **{field: base + self._rng.uniform(-r, r, 3)})
        if kind == "wrong":
            v = np.array(getattr(sample, field), dtype=float)
            if unit == "mag":   # the field rotated about body z: its norm and dip unchanged
                c, s = math.cos(WRONG_SENSOR["mag"]), math.sin(WRONG_SENSOR["mag"])
                v = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
            else:
                v = v + np.array(WRONG_SENSOR[unit])
            return replace(sample, **{field: v})
        return sample

    def _baro(self, baro, kind: str):
        if kind == "off" or (kind == "intermittent" and self._lost()):
            return None
        if kind == "stuck":
            last = self._last.get("baro", baro)
            return replace(baro, alt_m=last.alt_m, pressure_hpa=last.pressure_hpa)
        if kind == "garbage":
            return _baro_moved(baro, float(self._rng.uniform(-GARBAGE_RANGE["baro"], GARBAGE_RANGE["baro"])))
        if kind == "wrong":
            return _baro_moved(baro, WRONG_SENSOR["baro"])
        return baro

    def _gps(self, gps, kind: str):
        if kind == "off" or (kind == "intermittent" and self._lost()):
            return None
        if kind == "stuck":
            last = self._last.get("gps", gps)
            return replace(gps, lat_deg=last.lat_deg, lon_deg=last.lon_deg, alt_m=last.alt_m,
                           vel_W=np.array(last.vel_W))
        if kind == "garbage":
            r = GARBAGE_RANGE["gps"]
            d = self._rng.uniform(-r, r, 3)
            deg = d / 111_320.0  # m -> degrees, roughly: garbage needs no geodesy
            return replace(gps, lat_deg=gps.lat_deg + deg[0], lon_deg=gps.lon_deg + deg[1],
                           alt_m=gps.alt_m + d[2], vel_W=self._rng.uniform(-r, r, 3) * 0.1)
        if kind == "wrong":
            d = np.array(WRONG_SENSOR["gps"]) / 111_320.0
            return replace(gps, lat_deg=gps.lat_deg + d[0], lon_deg=gps.lon_deg + d[1],
                           alt_m=gps.alt_m + WRONG_SENSOR["gps"][2])
        return gps


def _baro_moved(baro, d_alt_m: float):
    """``baro`` reading ``d_alt_m`` higher: the altitude and, through the ISA, the pressure."""
    from sitl.sensors import isa_pressure_hpa

    alt = baro.alt_m + d_alt_m
    dp = isa_pressure_hpa(alt) - isa_pressure_hpa(baro.alt_m)
    return replace(baro, alt_m=alt, pressure_hpa=baro.pressure_hpa + dp)
