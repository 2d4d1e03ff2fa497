"""The plant's sensor suite: IMU, magnetometer, barometer, position fix, optional GPS (design.md §3.6).

One :meth:`SensorSuite.measure` per link step (the IMU rate), in time order. All values are
in the paper frames (W z-up, B forward-left-up) and SI; the link converts to FRD/NED.

IMU (every call; dt from the previous call's stamp, 0 on the first)::

    b_g ← b_g + σ_bg,rw √dt n,   gyro_B  = Ω_B + b_g + σ_g n
    b_a ← b_a + σ_ba,rw √dt n,   accel_B = f_B + b_a + σ_a n       (f_B given: specific force,
                                                                    ground contact included)
    b_g(0), b_a(0) ~ U(-bias0, +bias0) per axis (fixed turn-on bias)

Magnetometer: ``field_B = R_WBᵀ w_from_ned(mag_field_ned) + σ_m n``.
Barometer: ``alt = z_W + d + σ_b n`` with the drift ``d ← d + σ_d √Δt n`` (Δt since the last
baro sample); ``pressure`` is the ISA (ISO 2533 troposphere) pressure at ``home.alt_m + alt``,
so the two fields agree.
Position fix: measured at its own rate, ``pos_W + σ_f n``, delivered ``fix_latency`` later;
``PositionFix.time_us`` is the measurement time and ``var_m2 = fix_noise²`` per axis. Should two
fixes become due at the same step (link slower than the fix rate), the newest is returned.
GPS (if ``gps_enabled``): horizontal ``gps_noise`` and vertical ``gps_noise_v`` per axis,
velocity ``gps_vel_noise``; latitude/longitude by the flat-earth conversion of
:class:`autopilot.model.geo.Home` (exact to well under a millimetre over a SITL flight); no latency.

Rates: a sensor whose rate does not divide the link rate emits at the first step whose
time has reached its next sample time ``t0 + round(n 1e6 / rate)`` µs (t0 the first call), and
is stamped with that step's time; the sample count never drifts (n, not a running sum).

Time must not go backwards between calls except for a plant reset: then the schedules restart
at the new time and the fixes in flight are dropped (biases carry on).

``noiseless: true`` turns every noise, bias, drift and latency off: exact truth, at the same
rates. The reported variances (``var_m2``, ``eph_m``, ``epv_m``) stay the configured nominal
values so an estimator fed with them stays well conditioned.

Determinism: six child generators of the seed (turn-on bias, IMU, magnetometer, barometer,
fix, GPS), so enabling one sensor does not change another's noise. Normals are drawn in
blocks (the same stream as per-step draws: numpy's ``standard_normal`` does not depend on the
chunking) and the arithmetic is scalar, which keeps a call near 10 µs.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from autopilot.model.airframe import ConfigError
from autopilot.model.datatypes import BaroSample, GpsFix, ImuSample, MagSample, PositionFix, TruthState
from autopilot.model.frames import w_from_ned
from autopilot.model.geo import Home
from sitl.config import section_to_kwargs
from sitl.wind import child_generators

__all__ = ["SensorParams", "SensorSuite", "SensorSamples", "make_sensors", "isa_pressure_hpa", "RateSchedule"]

#: What one measurement returns: the IMU sample and, where due, mag, baro, fix and GPS (else None).
SensorSamples = tuple[ImuSample, MagSample | None, BaroSample | None, PositionFix | None, GpsFix | None]

# ISO 2533 standard atmosphere, troposphere (physical constants, not settings)
ISA_P0_PA = 101325.0          # sea-level pressure [Pa]
ISA_T0_K = 288.15             # sea-level temperature [K]
ISA_LAPSE_K_PER_M = 0.0065    # temperature lapse rate [K/m]
ISA_EXPONENT = 5.255877       # g0 M / (R* L) [-]
PA_PER_HPA = 100.0
US_PER_S = 1_000_000


def isa_pressure_hpa(alt_amsl_m: float) -> float:
    """ISA static pressure [hPa] at ``alt_amsl_m`` [m] (troposphere, below 11 km)."""
    return ISA_P0_PA * (1.0 - ISA_LAPSE_K_PER_M * alt_amsl_m / ISA_T0_K) ** ISA_EXPONENT / PA_PER_HPA


def _rotate_into_body(q_WB: np.ndarray, v_W: np.ndarray) -> np.ndarray:
    """R_WBᵀ v_W for the unit quaternion q_WB (scalar first), in scalar math for speed
    (equals ``v_W @ autopilot.model.frames.quat_to_R(q_WB)``; checked by the tests)."""
    return np.array(_rotate_into_body_floats(q_WB.tolist(), v_W.tolist()))


def _rotate_into_body_floats(q_WB, v_W) -> tuple[float, float, float]:
    """:func:`_rotate_into_body` of Python floats ``(w, x, y, z)`` and ``(vx, vy, vz)``, as floats."""
    w, x, y, z = q_WB
    vx, vy, vz = v_W
    x, y, z = -x, -y, -z                       # rotate by the conjugate: W -> B
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


@dataclass(frozen=True)
class SensorParams:
    """The ``sensors`` section of params/sim.yaml (units as there: rad/s, m/s², gauss, m, s, Hz)."""

    noiseless: bool
    gyro_noise: float
    gyro_bias0: float
    gyro_bias_rw: float
    accel_noise: float
    accel_bias0: float
    accel_bias_rw: float
    mag_rate_hz: float
    mag_noise: float
    mag_field_ned: list
    baro_rate_hz: float
    baro_noise: float
    baro_drift_rw: float
    fix_rate_hz: float
    fix_noise: float
    fix_latency: float
    gps_enabled: bool
    gps_rate_hz: float
    gps_noise: float
    gps_noise_v: float
    gps_vel_noise: float

    @classmethod
    def from_section(cls, section: dict) -> SensorParams:
        """Build from ``load_sim_config()['sensors']``; unknown, missing or bad keys raise ConfigError."""
        p = cls(**section_to_kwargs(section, cls, "sensors"))
        for name in ("mag_rate_hz", "baro_rate_hz", "fix_rate_hz", "gps_rate_hz"):
            if not getattr(p, name) > 0.0:
                raise ConfigError(f"sim config [sensors]: {name} must be > 0, got {getattr(p, name)}")
        for name in ("gyro_noise", "gyro_bias0", "gyro_bias_rw", "accel_noise", "accel_bias0",
                     "accel_bias_rw", "mag_noise", "baro_noise", "baro_drift_rw", "fix_noise",
                     "fix_latency", "gps_noise", "gps_noise_v", "gps_vel_noise"):
            if not getattr(p, name) >= 0.0:
                raise ConfigError(f"sim config [sensors]: {name} must be >= 0, got {getattr(p, name)}")
        if len(p.mag_field_ned) != 3:
            raise ConfigError("sim config [sensors]: mag_field_ned must have 3 components")
        return p


class RateSchedule:
    """Sample times ``t0 + round(n 1e6 / rate_hz)`` µs; :meth:`due` is True at the first step
    reaching the next one (then skips every sample time already passed)."""

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = float(rate_hz)
        self._t0: int | None = None
        self._n = 0
        self._next = 0

    def due(self, time_us: int) -> bool:
        """Whether a sample is due at ``time_us`` (call once per step, in time order)."""
        if self._t0 is None:
            self._t0 = self._next = time_us
        if time_us < self._next:
            return False
        while self._next <= time_us:
            self._n += 1
            self._next = self._t0 + round(self._n * US_PER_S / self.rate_hz)
        return True


class _Normals:
    """Standard normals from one generator, drawn in blocks and handed out as floats.

    numpy's ``standard_normal`` gives the same sequence however it is chunked, so this is the
    generator's own stream, only cheaper per sample than a call per step."""

    def __init__(self, rng: np.random.Generator, block: int) -> None:
        self._rng = rng
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def take(self, n: int) -> list[float]:
        """The next ``n`` normals."""
        i = self._i
        if i + n > len(self._buf):
            self._buf = self._buf[i:] + self._rng.standard_normal(self._block).tolist()
            i = 0
        self._i = i + n
        return self._buf[i:i + n]


_NORMAL_BLOCK = 1200      # normals drawn per generator call (100 IMU steps)


class SensorSuite:
    """All plant sensors; see the module docstring for the models."""

    def __init__(self, params: SensorParams, home: Home, seed: int | np.random.SeedSequence) -> None:
        self.p = params
        self.home = home
        rng_bias, *rngs = child_generators(seed, 6)
        self._n_imu, self._n_mag, self._n_baro, self._n_fix, self._n_gps = (
            _Normals(r, _NORMAL_BLOCK) for r in rngs)
        quiet = params.noiseless
        bg, ba = params.gyro_bias0, params.accel_bias0
        self._bias = [0.0] * 6                     # (gyro xyz, accel xyz) biases
        if not quiet:
            self._bias = rng_bias.uniform(-bg, bg, 3).tolist() + rng_bias.uniform(-ba, ba, 3).tolist()
        self.baro_drift = 0.0
        self._field_W = w_from_ned(params.mag_field_ned)
        self._field_W_floats = tuple(self._field_W.tolist())
        self._latency_us = 0 if quiet else round(params.fix_latency * US_PER_S)
        self._fix_var = np.full(3, params.fix_noise ** 2)
        self._fix_queue = deque()
        self._restart_schedules()
        self._gps_sig = (params.gps_noise,) * 2 + (params.gps_noise_v,) + (params.gps_vel_noise,) * 3

    @property
    def gyro_bias(self) -> np.ndarray:
        """The current gyro bias [rad/s], B frame."""
        return np.array(self._bias[:3])

    @property
    def accel_bias(self) -> np.ndarray:
        """The current accelerometer bias [m/s²], B frame."""
        return np.array(self._bias[3:])

    def _restart_schedules(self) -> None:
        """Time went backwards (the plant was reset): restart the rate schedules and drop the
        fixes in flight; biases, drift and the noise streams carry on."""
        p = self.p
        self._mag = RateSchedule(p.mag_rate_hz)
        self._baro = RateSchedule(p.baro_rate_hz)
        self._fix = RateSchedule(p.fix_rate_hz)
        self._gps = RateSchedule(p.gps_rate_hz)
        self._fix_queue.clear()
        self._t_last_us = None
        self._t_last_baro_us = None

    def measure(self, time_us: int, truth: TruthState, specific_force_B: np.ndarray) -> SensorSamples:
        """Sample every sensor due at ``time_us`` [µs] from ``truth`` and the specific force [m/s², B].

        Returns ``(imu, mag, baro, fix, gps)``; the IMU is always present, the others are None
        when not due (or, for GPS, disabled). Returned arrays are new (the caller may keep them).
        """
        p = self.p
        quiet = p.noiseless
        if self._t_last_us is not None and time_us < self._t_last_us:
            self._restart_schedules()
        dt = 0.0 if self._t_last_us is None else (time_us - self._t_last_us) / US_PER_S
        self._t_last_us = time_us

        # --- IMU: bias random walk, then white noise (scalar math: 3-vectors are cheaper so) --
        if quiet:
            imu = ImuSample(time_us, np.array(truth.omega_B, dtype=float),
                            np.array(specific_force_B, dtype=float))
        else:
            n0, n1, n2, n3, n4, n5, n6, n7, n8, n9, n10, n11 = self._n_imu.take(12)
            bgx, bgy, bgz, bax, bay, baz = self._bias
            if dt > 0.0:                                                 # random walk, σ √dt
                sq = math.sqrt(dt)
                kg, ka = sq * p.gyro_bias_rw, sq * p.accel_bias_rw
                bgx, bgy, bgz = bgx + kg * n6, bgy + kg * n7, bgz + kg * n8
                bax, bay, baz = bax + ka * n9, bay + ka * n10, baz + ka * n11
                self._bias = [bgx, bgy, bgz, bax, bay, baz]
            sg, sa = p.gyro_noise, p.accel_noise
            wx, wy, wz = truth.omega_B.tolist()
            fx, fy, fz = specific_force_B.tolist()
            imu = ImuSample(time_us,
                            np.array([wx + bgx + sg * n0, wy + bgy + sg * n1, wz + bgz + sg * n2]),
                            np.array([fx + bax + sa * n3, fy + bay + sa * n4, fz + baz + sa * n5]))

        # --- magnetometer --------------------------------------------------------------
        mag = None
        if self._mag.due(time_us):
            bx, by, bz = _rotate_into_body_floats(truth.q_WB.tolist(), self._field_W_floats)  # R_WBᵀ field_W
            if not quiet:
                # field + σ n per component in floats (the same operations as the array expression)
                nm = self._n_mag.take(3)
                s = p.mag_noise
                bx, by, bz = bx + s * nm[0], by + s * nm[1], bz + s * nm[2]
            mag = MagSample(time_us, np.array([bx, by, bz]))

        # --- barometer ----------------------------------------------------------------
        baro = None
        if self._baro.due(time_us):
            alt = float(truth.pos_W[2])
            if not quiet:
                nb = self._n_baro.take(2)
                if self._t_last_baro_us is not None:
                    dtb = (time_us - self._t_last_baro_us) / US_PER_S
                    self.baro_drift += p.baro_drift_rw * math.sqrt(dtb) * nb[1]
                alt += self.baro_drift + p.baro_noise * nb[0]
            self._t_last_baro_us = time_us
            baro = BaroSample(time_us, alt, isa_pressure_hpa(self.home.alt_m + alt))

        # --- position fix: measure now, deliver after the latency -----------------------
        if self._fix.due(time_us):
            x, y, z = truth.pos_W.tolist()
            if not quiet:
                nf = self._n_fix.take(3)
                s = p.fix_noise
                x, y, z = x + s * nf[0], y + s * nf[1], z + s * nf[2]
            self._fix_queue.append((time_us, np.array([x, y, z])))
        fix = None
        while self._fix_queue and self._fix_queue[0][0] + self._latency_us <= time_us:
            t_meas, pos = self._fix_queue.popleft()
            fix = PositionFix(t_meas, pos, self._fix_var.copy())

        # --- GPS --------------------------------------------------------------------------
        gps = None
        if p.gps_enabled and self._gps.due(time_us):
            x, y, z = truth.pos_W.tolist()
            vx, vy, vz = truth.vel_W.tolist()
            if not quiet:
                ng = self._n_gps.take(6)
                s = self._gps_sig
                x, y, z = x + s[0] * ng[0], y + s[1] * ng[1], z + s[2] * ng[2]
                vx, vy, vz = vx + s[3] * ng[3], vy + s[4] * ng[4], vz + s[5] * ng[5]
            # W -> NED: (x, y, z)_NED = (x, -y, -z)_W (autopilot.model.frames.ned_from_w)
            lat, lon, alt = self.home.to_global(x, -y, -z)
            gps = GpsFix(time_us, lat, lon, alt, np.array([vx, vy, vz]), p.gps_noise, p.gps_noise_v)

        return imu, mag, baro, fix, gps


def make_sensors(cfg: dict, home: dict, seed: int | np.random.SeedSequence) -> SensorSuite:
    """Build the suite from the ``sensors`` and ``home`` sections of ``load_sim_config()``.

    Parameters
    ----------
    cfg : the ``sensors`` section (plain ``{key: value}``).
    home : the ``home`` section: ``lat_deg``, ``lon_deg``, ``alt_m``.
    seed : int or SeedSequence; the same seed gives the same samples bit for bit.
    """
    params = SensorParams.from_section(cfg)
    if set(home) != {"lat_deg", "lon_deg", "alt_m"}:
        raise ConfigError(f"sim config [home]: expected lat_deg, lon_deg, alt_m; got {sorted(home)}")
    origin = Home(float(home["lat_deg"]), float(home["lon_deg"]), float(home["alt_m"]))
    return SensorSuite(params, origin, seed)
