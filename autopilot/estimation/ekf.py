"""The Navig8 15-state error-state EKF (design.md §5) on ``filterpy.kalman.ExtendedKalmanFilter``.

State: nominal ``p_W, v_W, q_WB, b_g, b_a`` propagated from every IMU sample; error
``δp, δv, δθ, δb_g, δb_a`` (15) carried by the covariance ``P`` (models.py gives the equations).
Updates -- position fix, 3-axis magnetometer, barometer -- each pass a chi-square innovation
gate; the accepted error is injected into the nominal state and reset.

Delayed fusion (PX4 EKF2's *fusion horizon*): the filter runs ``EKF_HORIZON`` behind the newest
IMU sample. IMU samples wait in a short buffer; measurements wait in per-sensor queues until the
filter reaches their own time stamp (``time_us`` is the measurement time), and are fused there,
against the state at that time. A measurement between two IMU epochs is fused at the first epoch
after it with its prediction moved back by ``dt_off = t_meas - t_epoch`` (``p + v dt_off``,
``(I - [ω]× dt_off) R_WBᵀ m_W``). The output predictor re-integrates the nominal state from the
delayed epoch over the buffered IMU samples on every IMU sample -- exact, and cheap at
a few buffered samples (20 ms = 2 at 100 Hz). The horizon is sized to the sensors (design.md §5.1):
it starts at ``EKF_HORIZON`` and a measurement that arrives older than the horizon grows it to
its measured delay (newest IMU stamp minus its stamp), up to ``EKF_HORIZON_MAX``; the delayed
filter then waits until the buffer spans the new horizon, and from then on measurements with
that delay are fused at their stamps. A measurement older than the delayed epoch by more than
one IMU period is dropped and counted (``stale``; those in flight when the horizon grows, and
any older than EKF_HORIZON_MAX). ``delayed_fusion=False`` is a study switch:
horizon 0 and every measurement fused at arrival against the current state (what a naive EKF does).

Magnetometer: full 3-axis field update (``h = R_WBᵀ m_W``) -- with a known, undisturbed field
(the sim's) it observes all three attitude angles. Barometer: not a state (the NEES stays 15-DOF);
a scalar offset estimator (PX4 style) learns ``alt - p_z`` while fixes are fused, and the
offset-corrected altitude is fused (R = noise² + offset variance) when the fix is starved
(``EKF_BARO_MODE`` = 1) or always (= 2).

Nothing escapes (design.md §5.2): an innovation covariance that cannot be inverted skips the
update (counted, ``singular``); any exception inside an input step is caught, counted and latches
divergence ("numerical fault") until :meth:`Navig8EKF.initialise`. Divergence tests: covariance
bounds, consecutive rejections, the running NIS average and the reset rate (EKF_DIV_RESETS resets
within EKF_DIV_RST_T).

Per-sensor consistency (EKF_SNS_ISO, design.md §5.3): the magnetometer and the barometer each
have a :class:`autopilot.estimation.isolation.SensorConsistency`; a sensor noisier than its model
is fused with its R scaled to its measured noise (held unfused while that scale settles), one
reading nonsense (EKF_SNS_FAIL) or silent (EKF_SNS_TOUT) is failed and no longer fused
(:meth:`Navig8EKF.sensor_faults`), and the magnetometer's rejections and NIS are then its own,
not the divergence tests'.

The fix (design.md §5.3): a step of its innovations far outside the gate that stays put over
EKF_EVP_JMP_N fixes, with the IMU-propagated state and the barometer against it, is a move of
the fix's frame: learnt as an offset (:meth:`Navig8EKF.fix_offset`), taken out of later fixes,
fused on and reported (:meth:`Navig8EKF.fix_reanchors`); a change of the source's reset_counter
re-anchors at once. A fix repeating its sample bit for bit while the state moves is failed as
stuck (:meth:`Navig8EKF.sensor_faults`), never fused nor reset to again.

IMU bias steps (EKF_IMU_BIAS, design.md §5.3.1): :class:`autopilot.estimation.imu_bias.ImuBiasCheck`
reads each update's normalised innovations; the magnetometer and the fix disagreeing together
name the gyro, the fix alone with the magnetometer agreeing the accelerometer
(:meth:`Navig8EKF.imu_faults`). The part's bias covariance is then reopened
(EKF_IMU_BIAS_GB / EKF_IMU_BIAS_AB) and the fix's rejection count and the magnetometer's and
barometer's consistency held for EKF_IMU_BIAS_H while it is re-learnt. Read only until it fires.

Backends: ``"numba"`` (default) runs the prediction and the updates in the njit kernels of
models.py. ``"filterpy"`` runs the same equations through ``ExtendedKalmanFilter.predict`` (F, Q)
and ``ExtendedKalmanFilter.update`` (HJacobian, Hx, R, Joseph form) -- the reference the fast path
is tested against (tests/unit/test_ekf.py), and 10-25x slower (bench/ekf.py: predict 80 µs against 7,
3-axis mag update 200 µs against 8). With the numba backend ``kf`` holds only the covariance
``kf.P`` (its ``x`` stays zero; ``y``, ``S``, ``K`` are not filled); the per-sensor NIS and test
ratios are in :meth:`Navig8EKF.health`.

Rejected ideas, measured: a heading-only magnetometer update (tilt from the accelerometer and the
fix alone) let tilt and horizontal accelerometer bias trade off inconsistently on the paper path
(NEES 150, roll error 1.4° against a 0.16° sigma) -- the 3-axis update is kept.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from autopilot.estimation import models as M
from autopilot.estimation.align import align_stationary, aligned_covariance
from autopilot.estimation.config import PARAM_NAMES, EkfConfig
from autopilot.estimation.health import COV_REASONS, EkfFlags, EkfHealth, InnovationHealth, SensorStats
from autopilot.estimation.imu_bias import ImuBiasCheck
from autopilot.estimation.isolation import SensorConsistency
from autopilot.model.datatypes import BaroSample, ImuSample, MagSample, NavState, PositionFix
from autopilot.model.frames import quat_conj, quat_mul, quat_to_R

__all__ = ["EkfConfig", "EkfFlags", "EkfStatus", "InnovationHealth", "EkfHealth", "Navig8EKF", "PARAM_NAMES"]


_isfinite = math.isfinite
#: a fix repeating its sample bit for bit this many times in a row is stuck (as SensorConsistency)
_FIX_N_STUCK = SensorConsistency.n_stuck


def _reopen(P: np.ndarray, sl: slice, var) -> None:
    """Decorrelate the error states ``sl`` of ``P`` from the rest and set their variances to
    ``var`` (a scalar or one per state): what a reset does to the covariance (design.md §5.2)."""
    P[sl, :] = 0.0
    P[:, sl] = 0.0
    P[sl, sl] = np.diag(np.broadcast_to(np.asarray(var, dtype=float), (sl.stop - sl.start,)))


def _all_finite(values: list) -> bool:
    """True if every float of ``values`` is finite (plain Python: cheaper than a compiled call)."""
    for v in values:
        if not _isfinite(v):
            return False
    return True


class EkfStatus(NamedTuple):
    """The cheap per-step view of the filter (what the autopilot acts on and telemetry summarises):
    the :class:`EkfHealth` flags, the P diagonal at the delayed epoch and the fix and magnetometer
    test ratios (latest NIS / gate), without the per-sensor snapshots."""

    diverged: bool
    starved: bool
    starved_imu: bool
    starved_fix: bool
    reason: str
    cov_diag: np.ndarray
    fix_ratio: float
    mag_ratio: float
    horizon_s: float = 0.0
    fix_stale: int = 0
    singular: int = 0
    faults: int = 0


@dataclass
class _Queue:
    items: deque = field(default_factory=deque)

    def push(self, m) -> None:
        if self.items and m.time_us < self.items[-1].time_us:
            self.items = deque(sorted([*self.items, m], key=lambda s: s.time_us))
        else:
            self.items.append(m)


class Navig8EKF:
    """15-state error-state EKF with a fusion horizon (module docstring).

    Call :meth:`align` or :meth:`initialise` first; then per IMU sample :meth:`predict`, and the
    ``update_*`` methods as measurements arrive (any order; their stamps decide where they are
    fused). :meth:`nav` is the output at the newest IMU time; :meth:`health` the status.
    """

    def __init__(self, cfg: EkfConfig):
        self.cfg = cfg
        self.kf = ExtendedKalmanFilter(dim_x=M.N_ERR, dim_z=3)
        self.kf.x = np.zeros(M.N_ERR)
        self._xn = np.zeros(M.N_NOM)
        self._xn[M.I_Q] = 1.0
        self._xo = self._xn.copy()
        self._F = np.zeros((M.N_ERR, M.N_ERR))
        self._FP = np.zeros((M.N_ERR, M.N_ERR))
        self._out = np.zeros(8)            # nis, accepted, y (3), S's diagonal (3): models._fuse
        self._qd_dt = -1.0
        self._qd = np.zeros(M.N_ERR)
        self._horizon_us = int(round(cfg.horizon_s * 1e6)) if cfg.delayed_fusion else 0
        self._horizon_max_us = (max(self._horizon_us, int(round(cfg.horizon_max_s * 1e6)))
                                if cfg.delayed_fusion else 0)
        alpha = 1.0 / cfg.nis_window
        self._fix = SensorStats(3, float(chi2.ppf(cfg.fix_gate_p, 3)), alpha)
        self._mag = SensorStats(3, float(chi2.ppf(cfg.mag_gate_p, 3)), alpha)
        self._baro = SensorStats(1, float(chi2.ppf(cfg.baro_gate_p, 1)), alpha)
        self._fix_floor = cfg.fix_noise ** 2
        self._mag_r = cfg.mag_noise ** 2
        self._baro_r = cfg.baro_noise ** 2
        self._imu_buf: deque = deque()
        self._qfix, self._qmag, self._qbaro = _Queue(), _Queue(), _Queue()
        self._fusers = ((self._qfix, self._fuse_fix), (self._qmag, self._fuse_mag),
                        (self._qbaro, self._fuse_baro))
        self._initialised = False
        self._t_d = 0          # delayed filter epoch [us]
        self._dt_d_us = 0      # last IMU period seen by the delayed filter [us]
        self._gyro_d = np.zeros(3)
        self._t_now = 0        # newest IMU stamp [us]
        self._dt_now_us = 0    # the newest IMU period [us] (advance_ahead's guess of the next)
        self._t_latest = 0     # newest stamp of any sensor [us]
        self._t_init = 0
        self._gyro_now = np.zeros(3)
        self._accel_now = np.array([0.0, 0.0, cfg.gravity])
        self._accel_l = [0.0, 0.0, cfg.gravity]   # the last accelerometer sample (the shock test)
        self._nav_out = np.zeros(9)
        self._bb = 0.0
        self._pbb = cfg.baro_p0 ** 2
        self._t_bb: int | None = None
        self._resets = 0
        self._reset_times: deque = deque()    # delayed-epoch stamps of the recent resets [us]
        self._imu_rejected = 0
        self._faults = 0                      # exceptions caught inside the filter (design.md §5.2)
        self._fault = ""                      # the first one (latches diverged until initialise)
        self._version = 0                     # bumped by every input; health() is cached on it
        self._health: EkfHealth | None = None
        self._health_version = -1
        self._div_pos_var = cfg.div_pos_sd ** 2
        self._div_att_var = cfg.div_att_sd ** 2
        # per-sensor consistency of the aiding sensors beside the fix (design.md §5.3)
        iso = {"fail_scale": cfg.sensor_fail_sd ** 2, "timeout_s": cfg.sensor_timeout_s}
        self._mag_iso = SensorConsistency(3, window=100, settle=25, **iso) if cfg.sensor_iso else None
        self._baro_iso = SensorConsistency(1, window=50, settle=12, **iso) if cfg.sensor_iso else None
        # re-anchoring of the fix (design.md §5.3): its frame's learnt offset, the jump being confirmed
        self._fix_off = np.zeros(3)           # subtracted from every fix [m, W]
        self._anchored = False                # an offset has been learnt (else fixes are used as they come)
        self._jump: list | None = None        # the confirming innovations of a candidate step [m]
        self._fix_rc: int | None = None       # the fix source's last reset_counter
        self._reanchors: list[tuple[int, np.ndarray, bool]] = []   # (time_us, jump [m], announced)
        self._baro_e: tuple[int, float, float] | None = None   # last baro residual (t_us, e [m], var [m²])
        # the fix's own stuck test (design.md §5.3): repeats bit for bit while the state moves
        self._fix_last: list | None = None
        self._fix_same = 0
        self._fix_p_first = np.zeros(3)
        self._fix_stuck_us: int | None = None
        # a bias step of the gyro or the accelerometer, told from a bad aiding sensor (design.md §5.3.1)
        self._imu_bias = (ImuBiasCheck(tau_s=cfg.imu_bias_tau_s, ratio=cfg.imu_bias_ratio,
                                       persist_s=cfg.imu_bias_persist_s, hold_s=cfg.imu_bias_hold_s)
                          if cfg.imu_bias else None)

    # --- initialisation ---------------------------------------------------------------------
    def initialise(self, time_us: int, pos_W, vel_W, q_WB, gyro_bias=None, accel_bias=None,
                   P0: np.ndarray | None = None) -> None:
        """Start the filter from a given state.

        Parameters
        ----------
        time_us : the state's time [µs] (sensor clock); later samples must be newer.
        pos_W, vel_W : (3,) position [m] and velocity [m/s], W frame.
        q_WB : (4,) attitude quaternion (w, x, y, z), body to world.
        gyro_bias, accel_bias : (3,) initial bias estimates [rad/s], [m/s²] (zeros if None).
        P0 : (15, 15) initial error covariance; default diagonal from EKF_P0_POS/VEL/ATT/GBIAS/ABIAS.

        Buffered IMU samples and queued measurements are dropped; the statistics are kept.
        """
        c = self.cfg
        xn = np.zeros(M.N_NOM)
        xn[M.I_P:M.I_P + 3] = pos_W
        xn[M.I_V:M.I_V + 3] = vel_W
        q = np.asarray(q_WB, dtype=float)
        xn[M.I_Q:M.I_Q + 4] = q / np.linalg.norm(q) * (1.0 if q[0] >= 0 else -1.0)
        xn[M.I_BG:M.I_BG + 3] = np.zeros(3) if gyro_bias is None else gyro_bias
        xn[M.I_BA:M.I_BA + 3] = np.zeros(3) if accel_bias is None else accel_bias
        if P0 is None:
            sig = np.repeat([c.p0_pos, c.p0_vel, c.p0_att, c.p0_gbias, c.p0_abias], 3)
            P0 = np.diag(sig ** 2)
        self._xn[:] = xn
        self._xo[:] = xn
        self.kf.P = np.array(P0, dtype=float, order="C")
        self.kf.x = np.zeros(M.N_ERR)
        self._version += 1
        self._t_d = self._t_now = self._t_init = int(time_us)
        self._dt_now_us = 0
        self._t_latest = max(self._t_latest, int(time_us))
        self._imu_buf.clear()
        for q in (self._qfix, self._qmag, self._qbaro):
            q.items.clear()
        self._reset_times.clear()
        self._fix_off = np.zeros(3)
        self._anchored = False
        self._jump = None
        self._baro_e = None
        self._fault = ""
        self._initialised = True

    def align(self, imu_samples, mag_samples, pos_W=None) -> None:
        """Stationary alignment (align.py): gyro bias = mean gyro, attitude by TRIAD from the mean
        specific force and field, vertical accel bias from ``|f̄| - g``, P0 with the tilt / accel-bias
        correlation.

        Parameters
        ----------
        imu_samples : sequence of ImuSample covering at least EKF_ALIGN_TIME (N samples at rate r
            cover N / r seconds), vehicle at rest.
        mag_samples : sequence of MagSample over the same window.
        pos_W : (3,) position [m] (e.g. the first fix); zeros if None (EKF_P0_POS applies).

        The filter starts at the last IMU stamp with zero velocity. Raises ValueError on too
        short a window.
        """
        imu_samples, mag_samples = list(imu_samples), list(mag_samples)
        if not imu_samples or not mag_samples:
            raise ValueError("align: needs IMU and magnetometer samples")
        n = len(imu_samples)
        span = (imu_samples[-1].time_us - imu_samples[0].time_us) * 1e-6
        covered = span * n / (n - 1) if n > 1 else 0.0
        if covered < self.cfg.align_time_s - 1e-6:
            raise ValueError(f"align: {covered:.3f} s of samples; EKF_ALIGN_TIME {self.cfg.align_time_s} s")
        c = self.cfg
        al = align_stationary([s.gyro_B for s in imu_samples], [s.accel_B for s in imu_samples],
                              [m.field_B for m in mag_samples], c.mag_field_W, c.gravity)
        P0 = aligned_covariance(al, c.p0_pos, c.p0_vel, c.p0_att, c.p0_abias, c.gyro_noise, c.accel_noise)
        pos = np.zeros(3) if pos_W is None else pos_W
        self.initialise(imu_samples[-1].time_us, pos, np.zeros(3), al.q_WB, al.gyro_bias, al.accel_bias, P0)
        self._gyro_now = self._gyro_d = np.asarray(imu_samples[-1].gyro_B, dtype=float)
        self._accel_now = np.asarray(imu_samples[-1].accel_B, dtype=float)

    # --- prediction ---------------------------------------------------------------------------
    def _guarded(self, step, arg) -> None:
        """Run one input step; an exception raised inside the filter is caught here, counted and
        latched as divergence ("numerical fault", design.md §5.2): nothing escapes the estimator."""
        try:
            step(arg)
        except Exception as exc:  # noqa: BLE001 - the estimator boundary: nothing escapes
            self._faults += 1
            self._version += 1
            if not self._fault:
                self._fault = f"{type(exc).__name__}: {exc}"

    def predict(self, imu: ImuSample) -> None:
        """Take one IMU sample (gyro [rad/s], specific force [m/s²], B frame, stamped ``time_us``).

        Buffers it, advances the delayed filter to ``newest - EKF_HORIZON`` (propagating the
        nominal state and P, and fusing the queued measurements it reaches at their stamps), and
        refreshes the output predictor. Ignored before initialisation and for a stamp not after the
        previous one. An exception inside is caught and latched as divergence (:meth:`_guarded`).
        """
        self._guarded(self._predict, imu)

    def _predict(self, imu: ImuSample) -> None:
        t = imu.time_us
        self._version += 1
        if t > self._t_latest:
            self._t_latest = t
        if not self._initialised or t <= self._t_now:
            return
        g = np.asarray(imu.gyro_B, dtype=float)
        a = np.asarray(imu.accel_B, dtype=float)
        al = a.tolist()
        if not _all_finite(g.tolist() + al):
            self._imu_rejected += 1           # a NaN/inf sample is dropped (starved_imu if it lasts)
            return
        self._dt_now_us = t - self._t_now
        self._t_now = t
        if self._mag_iso is not None:
            self._mag_iso.check_timeout(t, self._t_init)
            if self.cfg.baro_mode:
                self._baro_iso.check_timeout(t, self._t_init)
        det = self._imu_bias
        if det is not None:
            p = self._accel_l
            sh = det.shock
            if abs(al[0] - p[0]) > sh or abs(al[1] - p[1]) > sh or abs(al[2] - p[2]) > sh:
                det.shock_seen(t)             # a touchdown's shock is no bias (design.md §5.3.1)
            self._accel_l = al
        self._gyro_now = g
        self._accel_now = a
        self._imu_buf.append(imu)
        t_target = t - self._horizon_us
        buf = self._imu_buf
        while buf and buf[0].time_us <= t_target:
            self._step_delayed(buf.popleft())
        self._refresh_output()

    def advance_ahead(self) -> None:
        """Run now the delayed-filter steps the next :meth:`predict` will run, assuming its sample
        comes one IMU period after the newest (lockstep: it does).

        They need only what is already here: the buffered samples up to ``next - EKF_HORIZON`` and
        the measurements queued so far (a step's own measurements are queued after its predict,
        so they are never fused by it). The next predict then finds them done, and the filter is
        the same, bit for bit (tests/unit/test_ekf.py); the output state and the step's outputs are
        untouched until then. A shell calls this after answering the plant, off the critical
        path of the lockstep (autopilot.app). Should the next sample come earlier than assumed,
        the delayed filter is one period further behind the newest sample than the horizon asks:
        still correct, no longer bit-equal.
        """
        self._guarded(self._advance_ahead, None)

    def _advance_ahead(self, _unused) -> None:
        if not self._initialised or self._dt_now_us <= 0:
            return
        t_target = self._t_now + self._dt_now_us - self._horizon_us
        buf = self._imu_buf
        if buf and buf[0].time_us <= t_target:
            self._version += 1
            while buf and buf[0].time_us <= t_target:
                self._step_delayed(buf.popleft())

    def _step_delayed(self, imu: ImuSample) -> None:
        dt_us = imu.time_us - self._t_d
        dt = dt_us * 1e-6
        if dt != self._qd_dt:
            c = self.cfg
            self._qd = M.Q_diag(c.gyro_noise, c.accel_noise, c.gyro_bias_rw, c.accel_bias_rw, dt)
            self._qd_dt = dt
        g = np.asarray(imu.gyro_B, dtype=float)
        a = np.asarray(imu.accel_B, dtype=float)
        if self.cfg.backend == "numba":
            M.predict_kernel(self._xn, self.kf.P, g, a, dt, self.cfg.gravity, self._qd, self._F, self._FP)
        else:
            self.kf.F = M.F_matrix(self._xn, g, a, dt)
            self.kf.Q = np.diag(self._qd)
            self.kf.x = np.zeros(M.N_ERR)
            self.kf.predict()
            self.kf.P = np.ascontiguousarray(self.kf.P)
            M.propagate_nominal(self._xn, g, a, dt, self.cfg.gravity)
        self._t_d = imu.time_us
        self._dt_d_us = dt_us
        self._gyro_d = g
        for q, fuse in self._fusers:
            items = q.items
            while items and items[0].time_us <= self._t_d:
                m = items.popleft()
                if self._t_d - m.time_us > dt_us:
                    self._stats_of(q).stale += 1      # older than one IMU period: not fusable here
                    continue
                fuse(m, (m.time_us - self._t_d) * 1e-6)

    def _stats_of(self, q: _Queue) -> SensorStats:
        return self._fix if q is self._qfix else self._mag if q is self._qmag else self._baro

    def _refresh_output(self) -> None:
        xo = self._xo
        xo[:] = self._xn
        t = self._t_d
        for s in self._imu_buf:
            M.propagate_nominal(xo, np.asarray(s.gyro_B, dtype=float), np.asarray(s.accel_B, dtype=float),
                                (s.time_us - t) * 1e-6, self.cfg.gravity)
            t = s.time_us

    # --- updates --------------------------------------------------------------------------------
    def update_position(self, fix: PositionFix) -> None:
        """Position fix: ``pos_W`` (3,) [m] measured at ``fix.time_us`` (it may arrive late, up to
        EKF_HORIZON); R = diag(max(var_m2, EKF_FIX_NOISE²)) [m²]. Gated at EKF_FIX_GATE (3 DOF)."""
        self._arrive(fix, self._qfix, self._fix, self._fuse_fix)

    def update_mag(self, mag: MagSample) -> None:
        """Magnetometer: ``field_B`` (3,) [gauss] at ``mag.time_us``; 3-axis update against
        ``cfg.mag_field_W``, R = EKF_MAG_NOISE² I. Gated at EKF_MAG_GATE (3 DOF)."""
        self._arrive(mag, self._qmag, self._mag, self._fuse_mag)

    def update_baro(self, baro: BaroSample) -> None:
        """Barometer: ``alt_m`` [m, W z] at ``baro.time_us``. EKF_BARO_MODE: 0 ignored; 1 the offset
        is learnt while fixes are fused and the altitude fused only when the fix is starved; 2 always
        fused (R = EKF_BARO_NOISE² + offset variance). Gated at EKF_BARO_GATE (1 DOF)."""
        if self.cfg.baro_mode == 0:
            return
        self._arrive(baro, self._qbaro, self._baro, self._fuse_baro)

    def _arrive(self, m, queue: _Queue, stats: SensorStats, fuse) -> None:
        self._guarded(self._arrive_now, (m, queue, stats, fuse))

    def _arrive_now(self, args) -> None:
        m, queue, stats, fuse = args
        t = m.time_us
        self._version += 1
        if t > self._t_latest:
            self._t_latest = t
        if not self._initialised:
            return
        age = self._t_now - t
        if age > self._horizon_us and self._horizon_us < self._horizon_max_us:
            # measured delay beyond the horizon: the filter falls further behind the newest IMU
            # sample (it waits until the buffer spans the new horizon), so the next ones with this
            # delay are fused at their stamps; this one is already behind it (design.md §5.1)
            self._horizon_us = min(self._horizon_max_us, age)
        if not self.cfg.delayed_fusion:
            fuse(m, 0.0)                      # naive: the stamp is ignored
        elif t > self._t_d:
            queue.push(m)
            return
        elif self._t_d - t <= self._dt_d_us:
            fuse(m, (t - self._t_d) * 1e-6)   # late by less than one IMU period
        else:
            stats.stale += 1
            return
        self._refresh_output()

    def _fuse_fix(self, fix: PositionFix, dt_off: float) -> None:
        r = np.maximum(np.asarray(fix.var_m2, dtype=float), self._fix_floor)
        z = np.asarray(fix.pos_W, dtype=float)
        st = self._fix
        if self._fix_stuck_us is not None:
            return                            # failed (stuck): no longer fused (design.md §5.3)
        if self.cfg.sensor_iso and self._fix_repeats(z, r, dt_off, fix.time_us):
            return
        rc = getattr(fix, "reset_counter", 0)
        if rc != self._fix_rc:
            announced = self._fix_rc is not None
            self._fix_rc = rc
            if announced:
                # the source says its frame was reset (VISION_POSITION_ESTIMATE.reset_counter, as
                # PX4's EKF2 reads it): this fix's innovation is the jump, taken as the new offset
                pred = self._xn[0:3] + self._xn[3:6] * dt_off
                self._re_anchor(z - self._fix_off - pred, fix.time_us, True)
        if self._anchored:
            z = z - self._fix_off
        if self.cfg.backend == "numba":
            M.fuse_fix(self._xn, self.kf.P, z, r, dt_off, st.gate, self._out)
            if self._out[1] < -0.5:
                st.singular += 1              # S not invertible: skipped (design.md §5.2)
                return
        else:
            self._filterpy_update(z, M.H_fix(self._xn, dt_off), M.h_fix(self._xn, dt_off), np.diag(r),
                                  st.gate)
        st.record(self._out[0], self._out[1] > 0.5, fix.time_us)
        if self._out[1] > 0.5:
            self._jump = None
        elif self.cfg.fix_jump_sd > 0.0:
            self._check_jump(z, r, dt_off, fix.time_us)
        det = self._imu_bias
        if det is not None:
            o = self._out.tolist()
            det.observe("fix", fix.time_us, o[2:5], o[5:8], o[1] > 0.5,
                        self._recent_resets(self._t_d) == 0)   # a fix reset to is no witness (§5.3.1)
            part = det.update(self._t_d)
            if part is not None:
                self._imu_bias_step(part, z - self._xn[3:6] * dt_off, r)
            if det.holding(self._t_d):
                st.consecutive = 0            # the step's rejections are not the fix's (design.md §5.3.1)
        if self._out[1] < 0.5 and self.cfg.fix_reset and st.consecutive >= self.cfg.div_reject:
            last = st.last_accept_us if st.last_accept_us is not None else self._t_init
            if (self._t_d - last) * 1e-6 > self.cfg.fix_timeout_s:
                self._reset_to_fix(z - self._xn[3:6] * dt_off, r)

    def _fix_repeats(self, z: np.ndarray, r: np.ndarray, dt_off: float, t_us: int) -> bool:
        """The fix's stuck test (design.md §5.3): True once it has repeated its sample bit for bit
        SensorConsistency.n_stuck (20) times in a row while the IMU-propagated state moved more than
        three of its sigmas away from where it was at the first repeat (a real source's noise never
        repeats a sample; a noiseless one at rest may, and the state then does not move; a reset of
        the position restarts the count, the state's move there being the reset's). The fix is
        then failed as ``stuck``: never fused, nor reset to, again."""
        v = z.tolist()
        if v != self._fix_last:
            self._fix_last = v
            self._fix_same = 0
            self._fix_p_first = self._xn[0:3] + self._xn[3:6] * dt_off
            return False
        self._fix_same += 1
        if self._fix_same < _FIX_N_STUCK:
            return False
        moved = self._xn[0:3] + self._xn[3:6] * dt_off - self._fix_p_first
        if not float(moved @ moved) > 9.0 * float(np.max(r)):
            return False
        self._fix_stuck_us = int(t_us)
        self._jump = None
        return True

    def _check_jump(self, z: np.ndarray, r: np.ndarray, dt_off: float, t_us: int) -> None:
        """A rejected fix: is it a step of the fix's frame (design.md §5.3)? A candidate starts at a
        rejection right after an accepted fix whose innovation is at least EKF_EVP_JMP sigma; each
        later rejected fix must agree with the first within the fix gate (the difference of two
        innovations, against twice S); EKF_EVP_JMP_N of them make their mean jump an offset of the
        fix's frame, unless its vertical part is one the barometer shares."""
        xn, P = self._xn, self.kf.P
        y = z - M.h_fix(xn, dt_off)
        H = M.H_fix(xn, dt_off)
        S = H @ P @ H.T + np.diag(r)
        st = self._fix
        c = self.cfg
        jm = self._jump
        if jm is None:
            if st.consecutive != 1 or not self._out[0] >= c.fix_jump_sd ** 2:
                return
            jm = self._jump = [y]
        else:
            d = y - jm[0]
            if not float(d @ np.linalg.solve(2.0 * S, d)) <= st.gate:
                self._jump = None             # not a step: it keeps moving, or it is noise
                return
            jm.append(y)
        if len(jm) >= c.fix_jump_n:
            self._jump = None
            jump = np.mean(jm, axis=0)
            if self._baro_agrees(jump, S, t_us):
                self._re_anchor(jump, t_us, False)
                st.consecutive = 0

    def _baro_agrees(self, y: np.ndarray, S: np.ndarray, t_us: int) -> bool:
        """False if the fix's jump has a vertical part (beyond 3 sigma) and the last barometer
        sample (within EKF_FIX_TOUT, not failed) sits nearer the fix's height than the state's:
        the vehicle's height may really have changed, and that is not an offset."""
        be = self._baro_e
        if be is None or not abs(y[2]) > 3.0 * math.sqrt(S[2, 2]):
            return True
        if (t_us - be[0]) * 1e-6 > self.cfg.fix_timeout_s:
            return True
        if self._baro_iso is not None and self._baro_iso.failed:
            return True
        return abs(be[1]) <= abs(be[1] - y[2])

    def _re_anchor(self, jump: np.ndarray, t_us: int, announced: bool) -> None:
        """Take ``jump`` [m, W] as a move of the fix's frame: add it to the offset subtracted from
        every later fix, keep the state (design.md §5.3); reported by :meth:`fix_reanchors`."""
        if not _all_finite(jump.tolist()):
            return
        self._fix_off = self._fix_off + jump
        self._anchored = True
        self._reanchors.append((int(t_us), np.array(jump, dtype=float), announced))

    def fix_reanchors(self) -> list[tuple[int, np.ndarray, bool]]:
        """Every re-anchoring of the fix so far, in order: ``(time_us, jump, announced)``, the jump
        [m, W] taken as a move of the fix's frame, ``announced`` when the source's reset_counter
        said so (else the step was found in the innovations, EKF_EVP_JMP; design.md §5.3)."""
        return self._reanchors

    def fix_offset(self) -> np.ndarray:
        """The fix frame's learnt offset [m, W], subtracted from every fix (zeros until a
        re-anchoring)."""
        return self._fix_off.copy()

    def _reset_to_fix(self, pos_W: np.ndarray, r: np.ndarray) -> None:
        """PX4-style recovery after the fix has been rejected for EKF_FIX_TOUT: position to the fix,
        velocity and accelerometer-bias uncertainty back to their initial sigmas (decorrelated)."""
        c = self.cfg
        P = self.kf.P
        self._xn[0:3] = pos_W
        for sl, var in ((slice(0, 3), r), (slice(3, 6), c.p0_vel ** 2), (slice(9, 12), c.p0_gbias ** 2),
                        (slice(12, 15), c.p0_abias ** 2)):
            _reopen(P, sl, var)
        self._fix.consecutive = 0
        self._count_reset()

    def _fuse_mag(self, mag: MagSample, dt_off: float) -> None:
        iso = self._mag_iso
        if iso is not None and iso.failed:
            iso.last_us = mag.time_us
            return                            # failed: no longer fused (design.md §5.3)
        z = np.asarray(mag.field_B, dtype=float)
        if iso is not None:
            iso.observe_value(tuple(z.tolist()), mag.time_us)
            if iso.failed:
                return
        st = self._mag
        m_W = self.cfg.mag_field_W
        r = self._mag_r if iso is None else self._mag_r * iso.scale
        gate = st.gate if iso is None or not iso.holding else -1.0   # settling: observed, not fused
        if self.cfg.backend == "numba":
            M.fuse_mag(self._xn, self.kf.P, z, m_W, r, self._gyro_d, dt_off, gate, self._out)
            if self._out[1] < -0.5:
                st.singular += 1
                return
        else:
            self._filterpy_update(z, M.H_mag(self._xn, m_W, self._gyro_d, dt_off),
                                  M.h_mag(self._xn, m_W, self._gyro_d, dt_off), np.eye(3) * r, gate)
        st.record(self._out[0], self._out[1] > 0.5, mag.time_us)
        det = self._imu_bias
        if det is not None:
            o = self._out.tolist()
            det.observe("mag", mag.time_us, o[2:5], o[5:8], o[1] > 0.5,
                        iso is None or not iso.adapting)
            if det.holding(self._t_d):        # held while the IMU's bias is re-learnt (design.md §5.3.1)
                if iso is not None:
                    iso.last_us = mag.time_us
                return
        if iso is not None:
            iso.observe(self._out[0], mag.time_us)

    def _fuse_baro(self, baro: BaroSample, dt_off: float) -> None:
        c = self.cfg
        t = baro.time_us
        if self._t_bb is not None and t > self._t_bb:
            self._pbb += c.baro_drift_rw ** 2 * (t - self._t_bb) * 1e-6
        self._t_bb = t if self._t_bb is None else max(t, self._t_bb)
        st = self._baro
        iso = self._baro_iso
        if iso is not None and iso.failed:
            iso.last_us = t
            return                            # failed: no longer fused (design.md §5.3)
        if iso is not None:
            iso.observe_value((float(baro.alt_m),), t)
            if iso.failed:
                return
        baro_r = self._baro_r if iso is None else self._baro_r * iso.scale
        holding = iso is not None and iso.holding     # settling (design.md §5.3): observed, not fused
        gate = -1.0 if holding else st.gate
        fix_ok = (self._fix.last_accept_us is not None
                  and (self._t_d - self._fix.last_accept_us) * 1e-6 <= c.fix_timeout_s)
        alt = float(baro.alt_m)
        if c.baro_mode == 1 and fix_ok:
            # learn the offset against the fix-aided height: e = alt - p_z - b
            P = self.kf.P
            e = alt - (self._xn[2] + self._xn[5] * dt_off) - self._bb
            s = self._pbb + baro_r + P[2, 2]
            self._baro_e = (t, e, s)
            nis = e * e / s
            ok = nis <= gate
            if ok:
                k = self._pbb / s
                self._bb += k * e
                self._pbb *= 1.0 - k
            st.record(nis, ok, t)
            if self._imu_bias_seen((e,), (s,), ok, iso, t):
                return
            if iso is not None:
                iso.observe(nis, t)
            return
        r = baro_r + self._pbb
        self._baro_e = (t, alt - self._bb - (self._xn[2] + self._xn[5] * dt_off), r + self.kf.P[2, 2])
        if c.backend == "numba":
            M.fuse_baro(self._xn, self.kf.P, alt - self._bb, r, dt_off, gate, self._out)
            if self._out[1] < -0.5:
                st.singular += 1
                return
        else:
            self._filterpy_update(np.array([alt - self._bb]), M.H_baro(self._xn, dt_off),
                                  M.h_baro(self._xn, dt_off), np.array([[r]]), gate)
        accepted = self._out[1] > 0.5
        if holding:
            # a held sample counts with the gate's verdict at the model's noise, so that a run of
            # them still resets a height the gate keeps rejecting (with the fix gone the state, not
            # the barometer, may be what is wrong: design.md §5.2)
            e = alt - self._bb - (self._xn[2] + self._xn[5] * dt_off)
            accepted = e * e <= st.gate * (self.kf.P[2, 2] + self._baro_r + self._pbb)
        st.record(self._out[0], accepted, t)
        o = self._out.tolist()
        if self._imu_bias_seen(o[2:3], o[5:6], accepted and not holding, iso, t):
            st.consecutive = 0
            return
        if iso is not None:
            iso.observe(self._out[0], t)
        if self._out[1] < 0.5 and not fix_ok and c.fix_reset and st.consecutive >= c.div_reject:
            self._reset_height_to_baro(alt - self._bb - self._xn[5] * dt_off, r)
            if iso is not None:
                iso.restart()                 # its innovations measured the height's error, not its noise

    def _imu_bias_seen(self, y, s, ok: bool, iso, t_us: int) -> bool:
        """A barometer sample for the IMU bias-step test; True while the test holds the aiding
        sensors (design.md §5.3.1: the sample is not counted against the barometer)."""
        det = self._imu_bias
        if det is None:
            return False
        det.observe("baro", t_us, y, s, ok, iso is None or not iso.adapting)
        if not det.holding(self._t_d):
            return False
        if iso is not None:
            iso.last_us = t_us                # it came: held, not silent
        return True

    def _imu_bias_step(self, part: str, fix_W: np.ndarray, fix_r: np.ndarray) -> None:
        """A bias step of ``part`` (gyro or accel) detected (design.md §5.3.1): its bias covariance
        reopened to EKF_IMU_BIAS_GB / EKF_IMU_BIAS_AB (decorrelated), the attitude (gyro) or the
        velocity covariance (accel) grown by what such a step integrates since its evidence
        began, the position reset to the fix (accel: the step has moved it; ``fix_W``, ``fix_r``
        the fix at the filter's epoch and its variance), and the magnetometer's and barometer's
        consistency restarted (their innovations measured the IMU's error, not their noise)."""
        c = self.cfg
        P = self.kf.P
        det = self._imu_bias
        te = max(0.0, (self._t_d - det.onsets[part]) * 1e-6) + 2.0 * c.imu_bias_tau_s
        if part == "gyro":
            sb = c.imu_bias_gyro
            grow = ((slice(6, 9), (sb * te) ** 2),)
            sl = slice(9, 12)
        else:
            sb = c.imu_bias_accel
            grow = ((slice(3, 6), (sb * te) ** 2),)
            sl = slice(12, 15)
            self._xn[0:3] = fix_W
            _reopen(P, slice(0, 3), fix_r)
        _reopen(P, sl, sb ** 2)
        for g, var in grow:
            for i in range(g.start, g.stop):
                P[i, i] += var
        for iso in (self._mag_iso, self._baro_iso):
            if iso is not None:
                iso.restart()
        self._fix.consecutive = 0

    def imu_faults(self) -> list[tuple[str, str, int]]:
        """The IMU parts found wrong by the bias-step test, as ``(part, "wrong", time_us)``
        (design.md §5.3.1); empty with EKF_IMU_BIAS = 0."""
        det = self._imu_bias
        return [] if det is None else [(p, "wrong", t) for p, t in det.fired.items()]

    def _reset_height_to_baro(self, z_W: float, r: float) -> None:
        """With the fix gone the barometer is the only height aid: once it has been rejected
        EKF_DIV_REJECT times in a row (a touchdown transient can push its innovation past the
        gate, after which the vertical channel would integrate freely), reset the height to it
        and reopen the vertical velocity and accelerometer-bias uncertainty, as the fix reset
        does for the position."""
        c = self.cfg
        P = self.kf.P
        self._xn[2] = z_W
        for i, var in ((2, r), (5, c.p0_vel ** 2), (14, c.p0_abias ** 2)):
            _reopen(P, slice(i, i + 1), var)
        self._baro.consecutive = 0
        self._count_reset()

    def _count_reset(self) -> None:
        """A reset of the state (to the fix, or the height to the barometer): counted for the
        reset-rate test (design.md §5.2), and the fix's stuck test restarted (it measures the
        IMU's motion, not a reset's)."""
        self._fix_last = None
        self._resets += 1
        self._reset_times.append(self._t_d)

    def _recent_resets(self, now_us: int) -> int:
        """Resets within EKF_DIV_RST_T before ``now_us`` (the reset-rate test, design.md §5.2)."""
        rt = self._reset_times
        window_us = self.cfg.div_reset_window_s * 1e6
        while rt and now_us - rt[0] > window_us:
            rt.popleft()
        return len(rt)

    def _filterpy_update(self, z, H, hx, R, gate) -> None:
        """Reference update through ExtendedKalmanFilter.update (Joseph form), gated first."""
        kf = self.kf
        y = z - hx
        S = H @ kf.P @ H.T + R
        m = len(y)
        self._out[2:2 + m] = y
        self._out[5:5 + m] = np.diag(S)
        nis = float(y @ np.linalg.solve(S, y))
        self._out[0] = nis
        self._out[1] = 1.0 if nis <= gate else 0.0
        if not nis <= gate:
            return
        kf.x = np.zeros(M.N_ERR)
        kf.update(z, HJacobian=lambda _x: H, Hx=lambda _x: hx, R=R)
        P = np.ascontiguousarray(0.5 * (kf.P + kf.P.T))
        M.inject_reset(self._xn, P, np.asarray(kf.x, dtype=float).ravel())
        kf.P = P
        kf.x = np.zeros(M.N_ERR)

    # --- outputs --------------------------------------------------------------------------------
    def nav(self) -> NavState:
        """The estimate at the newest IMU time (output predictor): position, velocity, attitude,
        Euler angles, bias-corrected body rate (newest gyro), inertial acceleration
        ``R (f_m - b_a) + g_W`` and the bias estimates."""
        o = self._nav_out
        M.nav_kernel(self._xo, self._gyro_now, self._accel_now, self.cfg.gravity, o)
        # one copy of each buffer, then views into the copies (never written again): 2 copies, not 7
        xo = self._xo.copy()
        oc = o.copy()
        e = oc[6:9].tolist()
        return NavState(time_us=self._t_now, pos_W=xo[0:3], vel_W=xo[3:6], q_WB=xo[6:10],
                        euler=(e[0], e[1], e[2]), omega_B=oc[0:3], accel_W=oc[3:6], gyro_bias=xo[10:13],
                        accel_bias=xo[13:16])

    def covariance_now(self) -> np.ndarray:
        """P propagated from the delayed epoch to the newest IMU time (tests, logging)."""
        P = self.kf.P.copy()
        xn = self._xn.copy()
        t = self._t_d
        c = self.cfg
        for s in self._imu_buf:
            dt = (s.time_us - t) * 1e-6
            F = M.F_matrix(xn, s.gyro_B, s.accel_B, dt)
            Q = np.diag(M.Q_diag(c.gyro_noise, c.accel_noise, c.gyro_bias_rw, c.accel_bias_rw, dt))
            P = F @ P @ F.T + Q
            M.propagate_nominal(xn, np.asarray(s.gyro_B, dtype=float), np.asarray(s.accel_B, dtype=float),
                                dt, c.gravity)
            t = s.time_us
        return P

    def error_state(self, truth_pos, truth_vel, truth_q, truth_bg, truth_ba) -> np.ndarray:
        """δx (15) = truth ⊖ output estimate, attitude as the body-side rotation vector."""
        xo = self._xo
        dq = quat_mul(quat_conj(xo[M.I_Q:M.I_Q + 4]), np.asarray(truth_q, dtype=float))
        if dq[0] < 0:
            dq = -dq
        vn = float(np.linalg.norm(dq[1:]))
        dth = np.zeros(3) if vn < 1e-15 else dq[1:] * (2.0 * np.arctan2(vn, dq[0]) / vn)
        return np.concatenate([np.asarray(truth_pos) - xo[0:3], np.asarray(truth_vel) - xo[3:6], dth,
                               np.asarray(truth_bg) - xo[10:13], np.asarray(truth_ba) - xo[13:16]])

    def heading_sd(self) -> float:
        """1σ of the heading [rad] now: the world-z component of the attitude error,
        ``sqrt(uᵀ P_θθ u)`` with ``u = R_WBᵀ e_z`` (the error is body-side, design.md §5; P
        propagated to the newest IMU time, :meth:`covariance_now`). What the heading analysis
        of design.md §5.3 compares the heading error with."""
        u = quat_to_R(self._xo[M.I_Q:M.I_Q + 4])[2, :]          # Rᵀ e_z
        P = self.covariance_now()[6:9, 6:9]
        return float(math.sqrt(max(float(u @ P @ u), 0.0)))

    def nees(self, truth_pos, truth_vel, truth_q, truth_bg, truth_ba) -> float:
        """Normalised estimation error squared ``δxᵀ P⁻¹ δx`` (15 DOF) of the output state against
        the truth at the newest IMU time (P propagated there, :meth:`covariance_now`).

        Parameters
        ----------
        truth_pos, truth_vel : (3,) [m], [m/s] W; truth_q : (4,) q_WB; truth_bg, truth_ba : (3,)
            the sensor's true gyro [rad/s] and accelerometer [m/s²] biases.
        """
        dx = self.error_state(truth_pos, truth_vel, truth_q, truth_bg, truth_ba)
        return float(dx @ np.linalg.solve(self.covariance_now(), dx))

    def flags(self) -> EkfFlags:
        """The cheap per-step part of :meth:`health`: (diverged, starved, reason)."""
        starved_imu, starved_fix, reason = self._checks()
        return EkfFlags(bool(reason), starved_imu or starved_fix, reason)

    def status(self) -> EkfStatus:
        """Flags, P diagonal and test ratios now (the same values :meth:`health` reports), at a
        fraction of its cost."""
        starved_imu, starved_fix, reason = self._checks()
        return EkfStatus(bool(reason), starved_imu or starved_fix, starved_imu, starved_fix, reason,
                         self.kf.P.diagonal().copy(), self._fix.nis / self._fix.gate,
                         self._mag.nis / self._mag.gate, self._horizon_us / 1e6, self._fix.stale,
                         self._fix.singular + self._mag.singular + self._baro.singular, self._faults)

    def _checks(self) -> tuple[bool, bool, str]:
        c = self.cfg
        now = self._t_latest
        starved_imu = (now - self._t_now) * 1e-6 > c.imu_timeout_s
        last_fix = self._fix.last_accept_us if self._fix.last_accept_us is not None else self._t_init
        starved_fix = (now - last_fix) * 1e-6 > c.fix_timeout_s
        code = M.cov_check(self._xn, self.kf.P, self._div_pos_var, self._div_att_var)
        reason = "numerical fault" if self._fault else COV_REASONS[code]
        if reason:
            pass
        elif c.div_resets > 0 and self._recent_resets(now) >= c.div_resets:
            reason = "reset rate"
        elif max(self._fix.consecutive, self._mag_blamed().consecutive) >= c.div_reject:
            reason = "consecutive rejections"
        elif any(s.accepted >= c.nis_window and s.nis_avg > c.div_nis * s.dof
                 for s in (self._fix, self._mag_blamed())):
            reason = "innovation NIS average"
        return starved_imu, starved_fix, reason

    _NOT_BLAMED = SensorStats(3, 1.0, 1.0)   # never rejected, no NIS: what an isolated sensor adds

    def _mag_blamed(self) -> SensorStats:
        """The magnetometer's statistics as the divergence tests see them: with per-sensor
        consistency on (EKF_SNS_ISO), its rejections and NIS are its own (its noise scale and
        failure, design.md §5.3), not the estimator's."""
        return self._mag if self._mag_iso is None else self._NOT_BLAMED

    def sensor_faults(self) -> list[tuple[str, str, int]]:
        """The aiding sensors declared failed, as ``(sensor, cause, time_us)``: ``mag`` or
        ``baro``, ``off``, ``garbage`` or ``stuck``, and ``vio`` ``stuck`` (design.md §5.3); empty
        with EKF_SNS_ISO = 0."""
        out = []
        for name, iso in (("mag", self._mag_iso), ("baro", self._baro_iso)):
            if iso is not None and iso.failed:
                out.append((name, iso.cause, iso.failed_us))
        if self._fix_stuck_us is not None:
            out.append(("vio", "stuck", self._fix_stuck_us))
        return out

    def noise_scales(self) -> tuple[float, float]:
        """The magnetometer's and the barometer's noise scales now (R / R₀, 1 when nominal)."""
        return (1.0 if self._mag_iso is None else self._mag_iso.scale,
                1.0 if self._baro_iso is None else self._baro_iso.scale)

    def health(self) -> EkfHealth:
        """Health at the newest stamp seen (any sensor); the same object until the next input."""
        if self._health_version == self._version and self._health is not None:
            return self._health
        now = self._t_latest
        d = self.kf.P.diagonal().copy()
        starved_imu, starved_fix, reason = self._checks()
        self._health_version = self._version
        self._health = EkfHealth(
            time_us=now, initialised=self._initialised, fix=self._fix.snapshot(now),
            mag=self._mag.snapshot(now), baro=self._baro.snapshot(now), cov_diag=d,
            cov_trace=float(d.sum()), baro_offset_m=self._bb, resets=self._resets,
            imu_rejected=self._imu_rejected, starved_imu=starved_imu, starved_fix=starved_fix,
            starved=starved_imu or starved_fix, diverged=bool(reason), diverged_reason=reason,
            horizon_s=self._horizon_us / 1e6, faults=self._faults, fault=self._fault)
        return self._health
