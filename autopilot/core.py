"""The flight core: estimator + cascaded controller, one step per IMU sample (design.md §4, §5, §6.1).

This is the code both ways of flying run. The autopilot process's loop (:mod:`autopilot.loop`)
calls, for every new HIL_SENSOR, :meth:`FlightCore.estimate`, then the vehicle's step (which
gives the reference), then :meth:`FlightCore.control`, and after the actuator answer has gone
out :meth:`FlightCore.advance_ahead`; the in-process loop (``gcs_scripts.flight.inprocess``) calls
:meth:`FlightCore.step` (estimate, then control) with the plant's
:class:`~autopilot.model.datatypes.SensorFrame`. Data flows one way per step::

    SensorFrame -> EKF predict/updates -> NavState -> controller(ref) -> ActuatorCommand

Feedback modes:

* ``ekf`` (default): the outer loops use the EKF estimate; the INDI loops use the raw IMU
  (bias-corrected with the EKF's bias estimates) through their own filters.
* ``truth``: the paper's noiseless MATLAB setting. The outer loops use the plant's ground
  truth (HIL_STATE_QUATERNION, at float32 precision when the plant also sends ODOMETRY,
  ``--precise-truth``); the EKF does not run. The INDI loops still use the IMU sample
  (noiseless when the plant runs ``--noiseless``). Test mode only: a real vehicle has no truth.

Nothing escapes a step (design.md §5.2): the EKF catches its own faults (and reports them as
divergence); the control step is guarded here: an exception in it, or a non-finite command,
holds the last good command and is counted (:attr:`FlightCore.control_faults`,
:attr:`FlightCore.control_held`); :attr:`FlightCore.controller_ok` is False while it lasts, and
while the controller is not tracking (the failure detector: the time spent with the estimated
roll or pitch further than FD_FAIL_R / FD_FAIL_P from its command, or the position further than
FD_FAIL_POS from the reference and moving away at more than FD_FAIL_POS per second, less a
quarter of the time within, reaches FD_FAIL_T; the commander's
controller failsafe acts COM_CTL_FAIL_T later). A non-finite estimate
makes :attr:`FlightCore.estimator_ok` False and the estimate unusable
(:attr:`FlightCore.estimate_usable`: the estimator failsafe terminates instead of landing).

Actuator telemetry (``frame.actuators``: the rotor speeds and tilts the plant's ESCs and servos
report, design.md §6.1) is handed to the controller when it is at most ``NI_ACT_FB_TMO`` old
and within the airframe's limits: it identifies the actuator time constants (``NI_ACT_ID``) and,
with ``NI_ACT_FB = 1``, is the INDI loops' actuator state; a step of ``NI_ACT_FB = 1`` without it
flies on the model and is counted in :attr:`FlightCore.act_fallbacks` (design.md §4.2).

The estimator first aligns: it collects ``EKF_ALIGN_T`` seconds of IMU and magnetometer
samples at rest (gyro bias from the mean, attitude by TRIAD) and takes position from the
first fix. Until then :attr:`FlightCore.aligned` is False and the core commands the
actuators it was given at :meth:`reset` (rotors stopped on the ground, or the hover trim).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.actuator_faults import ACTUATOR_UNITS, ActuatorFaultDetector
from autopilot.control.controller import CascadeController, ControlGains, ControlOutput
from autopilot.estimation.ekf import EkfConfig, Navig8EKF
from autopilot.estimation.health import UNUSABLE_REASONS
from autopilot.estimation.imu_check import ImuPlausibility
from autopilot.fault_log import DetectedFault, FaultLog
from autopilot.model import frames
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import (
    ActuatorCommand,
    ActuatorState,
    ImuSample,
    NavState,
    Reference,
    SensorFrame,
    TruthState,
)
from autopilot.params.store import ParamStore

__all__ = ["FlightCore", "CoreOutput", "nav_from_truth", "warm_up", "FEEDBACK_MODES"]

FEEDBACK_MODES = ("ekf", "truth")


@dataclass(slots=True)
class CoreOutput:
    """One step's result: the command sent, the feedback used, the controller's internals."""

    cmd: ActuatorCommand
    nav: NavState | None
    control: ControlOutput | None
    aligned: bool


def nav_from_truth(truth: TruthState, gyro_bias=None, accel_bias=None) -> NavState:
    """A NavState made of ground truth (the truth-feedback test mode)."""
    z3 = np.zeros(3)
    return NavState(
        time_us=truth.time_us,
        pos_W=truth.pos_W,
        vel_W=truth.vel_W,
        q_WB=truth.q_WB,
        euler=frames.euler_from_quat(truth.q_WB),
        omega_B=truth.omega_B,
        accel_W=truth.accel_W,
        gyro_bias=z3 if gyro_bias is None else gyro_bias,
        accel_bias=z3 if accel_bias is None else accel_bias,
    )


#: The largest lead of a slow tilt (design.md §5.4): a tilt slower than about 50 times its model
#: is held as a stuck one, with the actuator failsafe.
LEAD_MAX = 50.0


class FlightCore:
    """Estimator and controller of one vehicle.

    Parameters
    ----------
    airframe : Airframe
        The vehicle model (``params/navig8.yaml``).
    params : ParamStore
        Gains and tunables; changes take effect at the next step (live tuning).
    mag_field_W : ndarray, shape (3,)
        Earth magnetic field in the world frame [gauss].
    dt_s : float
        Nominal step (1 / IMU rate) [s].
    feedback : {"ekf", "truth"}
    """

    def __init__(
        self, airframe: Airframe, params: ParamStore, mag_field_W, dt_s: float, feedback: str = "ekf"
    ):
        if feedback not in FEEDBACK_MODES:
            raise ValueError(f"feedback must be one of {FEEDBACK_MODES}, got {feedback!r}")
        self.airframe = airframe
        self.params = params
        self.feedback = feedback
        self.dt_s = float(dt_s)
        self.mag_field_W = np.asarray(mag_field_W, dtype=float)
        self.controller = CascadeController(airframe, ControlGains.from_params(params), self.dt_s)
        self.ekf = Navig8EKF(EkfConfig.from_params(params, self.mag_field_W, airframe.gravity))
        self._gains_dirty = False
        params.on_change(self._on_param_change)
        self._align_imu: list = []
        self._align_mag: list = []
        self._align_fix = None
        self.aligned = False
        self._hold_cmd: ActuatorCommand | None = None
        self._controller_ready = False
        self._health = None
        self._status = None
        self.last: CoreOutput | None = None
        #: Steps flown on the actuator model because NI_ACT_FB = 1 had no fresh measurement.
        self.act_fallbacks = 0
        #: The actuator feedback of the last controlled step: None (modelled by choice, or not
        #: flying), "measured", or "fallback" (measured wanted, none fresh: the model).
        self.act_source: str | None = None
        #: exceptions caught in the control step; steps whose command was held (exception,
        #: non-finite input or command); the first exception's text
        self.control_faults = 0
        self.control_held = 0
        self.control_fault = ""
        self._holding = False         # the command is being held (design.md §5.2)
        self.tracking = ""            # why the failure detector says the controller is not tracking
        self._fd_bad_s = 0.0          # the failure detector's leaky time beyond its bounds [s]
        self._fd_why = ""
        self._fd = self._fd_limits()
        self._nav_finite = True
        self._last_good: ActuatorCommand | None = None
        #: the failures detected so far, each once (design.md §5.3); new_faults: this step's
        self.fault_log = FaultLog()
        self.imu_check = self._imu_check()   # a stuck or garbage gyro / accelerometer (design.md §5.3)
        self._flying = False
        self._imu: ImuSample | None = None   # the IMU sample the estimator used this step
        self.new_faults: list[DetectedFault] = []
        self.actuator_faults = ActuatorFaultDetector(airframe, dt=self.dt_s)
        self._cmd_phys: tuple | None = None   # the physical command sent last step (detection)
        self._lead: dict[int, float] = {}
        self._dbeta_scale = (airframe.blade_main.dbeta_scale, airframe.blade_tail.dbeta_scale)

    # --- configuration ------------------------------------------------------------------
    def _on_param_change(self, name: str, value: float) -> None:
        self._gains_dirty = True

    def _refresh_gains(self) -> None:
        if self._gains_dirty:
            self.controller.set_gains(ControlGains.from_params(self.params))
            self._fd = self._fd_limits()
            self.imu_check.configure(*self._imu_settings())   # its state kept
            self._gains_dirty = False

    def _imu_settings(self) -> tuple[int, float, float, float]:
        """The IMU plausibility test's parameters (EKF_IMU_*, design.md §5.3)."""
        p = self.params
        return (int(p["EKF_IMU_STK_N"]), float(p["EKF_IMU_GJMP"]), float(p["EKF_IMU_AJMP"]),
                float(p["EKF_IMU_JMP_N"]))

    def _imu_check(self) -> ImuPlausibility:
        n_stuck, gyro_jump, accel_jump, n_jump = self._imu_settings()
        return ImuPlausibility(n_stuck=n_stuck, gyro_jump=gyro_jump, accel_jump=accel_jump, n_jump=n_jump)

    def _fd_limits(self) -> tuple[float, float, float, float]:
        p = self.params
        return (math.radians(p["FD_FAIL_R"]), math.radians(p["FD_FAIL_P"]), float(p["FD_FAIL_POS"]),
                float(p["FD_FAIL_T"]))

    @property
    def actuator_ok(self) -> bool:
        """No failed actuator the path cannot be flown without (design.md §5.4): a failed tilt
        (its x force now comes from the pitch attitude, the path's θ given up) or a dead rotor;
        the commander's actuator failsafe (COM_ACT_FAIL_ACT, default land) acts on it, or
        terminates for a dead rotor (:attr:`actuator_terminal`)."""
        return not any(i in (3, 4) or k == "off" for i, k in self.controller.failed_actuators.items())

    @property
    def actuator_terminal(self) -> bool:
        """A rotor is dead (design.md §5.4): beyond the airframe (without a main rotor the landing
        on what remains tips over; without the tail it drifts 200 m away on the way down); with
        COM_ACT_TERM = 1 (default) the actuator failsafe terminates instead."""
        f = self.controller.failed_actuators
        return f.get(0) == "off" or f.get(1) == "off" or f.get(2) == "off"

    @property
    def controller_ok(self) -> bool:
        """The controller makes its commands (none held) and tracks them (the failure detector)."""
        return not self._holding and not self.tracking

    def reset(self, hold_cmd: ActuatorCommand, actuator_state: ActuatorState) -> None:
        """Start over: forget the alignment; until aligned, command ``hold_cmd``.

        ``actuator_state`` is the physical actuator state that ``hold_cmd`` holds (used to
        start the controller's actuator model and INDI filters in steady state).
        """
        self._align_imu, self._align_mag, self._align_fix = [], [], None
        self.aligned = self.feedback == "truth"
        self._hold_cmd = hold_cmd
        self._hold_state = actuator_state
        self._controller_ready = False
        self.ekf = Navig8EKF(EkfConfig.from_params(self.params, self.mag_field_W, self.airframe.gravity))
        self.last = None
        self._holding = False
        self.tracking = ""
        self._fd_bad_s = 0.0
        self._nav_finite = True
        self._last_good = None
        self.fault_log.clear()
        self.imu_check = self._imu_check()
        self.new_faults = []
        self.actuator_faults = ActuatorFaultDetector(self.airframe, dt=self.dt_s)
        self._cmd_phys = None
        self._lead.clear()
        self.controller.failed_actuators.clear()
        self.controller.slow_tilts.clear()
        al = self.controller.allocator
        al.fixed.clear()
        al.stuck_speed.clear()
        al.stuck_pitch.clear()
        al.fixed_tilt.clear()

    # --- one step -------------------------------------------------------------------------
    def _estimate(self, frame: SensorFrame) -> NavState | None:
        """EKF predict from the IMU, then the updates this frame carries."""
        if not self.aligned:
            self._align_imu.append(frame.imu)
            if frame.mag is not None:
                self._align_mag.append(frame.mag)
            if frame.fix is not None:
                self._align_fix = frame.fix
            need = int(round(self.ekf.cfg.align_time_s / self.dt_s))
            if len(self._align_imu) >= need and self._align_mag and self._align_fix is not None:
                self.ekf.align(self._align_imu, self._align_mag, self._align_fix.pos_W)
                self.aligned = True
                return self.ekf.nav()
            return None
        imu = frame.imu
        chk = self.imu_check
        chk.update(frame.time_us, imu.gyro_B, imu.accel_B, self._flying)
        if chk.failed:   # a failed part is fed as lost: the IMU starves (design.md §5.3)
            nan3 = np.full(3, math.nan)
            imu = ImuSample(imu.time_us, nan3 if "gyro" in chk.failed else imu.gyro_B,
                            nan3 if "accel" in chk.failed else imu.accel_B)
        self._imu = imu
        self.ekf.predict(imu)
        if frame.fix is not None:
            self.ekf.update_position(frame.fix)
        if frame.mag is not None:
            self.ekf.update_mag(frame.mag)
        if frame.baro is not None:
            self.ekf.update_baro(frame.baro)
        return self.ekf.nav()

    def estimate(self, frame: SensorFrame) -> NavState | None:
        """Run the estimator on this frame; the feedback the outer loops will use (None until
        aligned). The estimator runs whatever the arming state, so the vehicle is aligned and
        converged before it is armed."""
        self._refresh_gains()
        self._health = None
        self._status = None
        self.new_faults = []
        ekf_nav = self._estimate(frame) if self.feedback == "ekf" else None
        if self.feedback == "truth":
            return nav_from_truth(frame.truth)
        if ekf_nav is not None:
            p, v, e = ekf_nav.pos_W, ekf_nav.vel_W, ekf_nav.euler
            self._nav_finite = math.isfinite(p[0] + p[1] + p[2] + v[0] + v[1] + v[2] + e[0] + e[1] + e[2])
            self._detect_sensor_faults(frame)
        return ekf_nav

    def _detect_sensor_faults(self, frame: SensorFrame) -> None:
        """This step's newly detected sensor failures (design.md §5.3): the estimator's failed
        aiding sensors and IMU bias steps (§5.3.1), a starved fix, a starved IMU (which part: the
        non-finite one)."""
        ekf = self.ekf
        s = self.status()
        imu_failed = None
        chk = self.imu_check.failed
        new = []
        if chk:   # the plausibility test's cause first: the starvation that follows is the same unit
            part = "gyro" if "gyro" in chk else "accel"
            cause, t_fail = chk[part]
            new = self.fault_log.update(t_fail, (), False, part, cause)
        if s.starved_imu and not chk:
            g, a = frame.imu.gyro_B, frame.imu.accel_B
            imu_failed = ("gyro" if not math.isfinite(g[0] + g[1] + g[2])
                          else "accel" if not math.isfinite(a[0] + a[1] + a[2]) else "gyro")
        # a fix starving because the IMU is gone (the filter cannot run) is the IMU's failure, not
        # the fix's: not reported as one (design.md §5.3)
        starved_fix = s.starved_fix and not (chk or s.starved_imu)
        new += self.fault_log.update(frame.time_us, ekf.sensor_faults() + ekf.imu_faults(), starved_fix,
                                     imu_failed, reanchors=ekf.fix_reanchors())
        self.new_faults = new

    def advance_ahead(self) -> None:
        """After the step's answer has gone out: the estimator's delayed-filter work of the next
        step, done now (:meth:`Navig8EKF.advance_ahead`: the same result, off the critical path).
        Call it after everything that reads this step's estimator status."""
        if self.feedback == "ekf" and self.aligned:
            self.ekf.advance_ahead()

    def health(self):
        """The EKF's full health at this step (built on demand, then cached for the step; the
        per-step path reads the cheaper :meth:`status`)."""
        if self._health is None:
            self._health = self.ekf.health()
        return self._health

    def status(self):
        """The EKF's cheap status at this step (:meth:`Navig8EKF.status`: flags, P diagonal, test
        ratios; computed once per step, then cached)."""
        if self._status is None:
            self._status = self.ekf.status()
        return self._status

    def control(
        self, frame: SensorFrame, nav: NavState | None, ref: Reference | None, armed: bool
    ) -> CoreOutput:
        """Control toward ``ref`` from ``nav`` (``ref`` None or disarmed: rotors off)."""
        self._flying = bool(armed) and ref is not None
        t = frame.time_us
        if nav is None or not self.aligned:
            out = CoreOutput(cmd=self._hold(t), nav=nav, control=None, aligned=False)
        elif ref is None or not armed:
            self._controller_ready = False
            self._holding = False
            self.tracking = ""
            self._fd_bad_s = 0.0
            out = CoreOutput(
                cmd=ActuatorCommand(t, 0.0, 0.0, 0.0, 0.0, 0.0, False), nav=nav, control=None, aligned=True
            )
        else:
            measured = self._measured_actuators(frame)
            if not self._controller_ready:
                # the actuator model and the filters start in the steady state of the hold state
                # (consistent with the filters' accelerometer start); with NI_ACT_FB = 1 the first
                # measurement then enters through the filter like any later one (design.md §4.2)
                self.controller.reset(
                    nav,
                    self._hold_state
                    if self._hold_state is not None
                    else ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0),
                )
                self._controller_ready = True
            self._detect_actuator_faults(frame, measured)
            out = self._control(t, frame, nav, ref, measured)
        if out.control is None:
            self._cmd_phys = None
            self.actuator_faults.reset()
        else:
            c, a = out.cmd, self.airframe
            sm, st = self._dbeta_scale
            self._cmd_phys = (c.w1 * a.omega_main_max, c.tail * a.omega_tail_max, c.w3 * a.omega_main_max,
                              c.a1 * a.tilt_max, c.a3 * a.tilt_max, c.b1 * sm, c.b2 * st, c.b3 * sm)
        self.last = out
        return out

    def _detect_actuator_faults(self, frame: SensorFrame, measured: ActuatorState | None) -> None:
        """Stuck and dead actuators from the telemetry against the command held (design.md §5.4);
        a new one is reported once and flown around (the allocation holds it at its measured state)."""
        m = None if measured is None else (measured.omega1, measured.omega2, measured.omega3,
                                           measured.alpha1, measured.alpha3, measured.dbeta1,
                                           measured.dbeta2, measured.dbeta3)
        for i, kind in self.actuator_faults.update(self._cmd_phys, m):
            unit, inst = ACTUATOR_UNITS[i]
            if i in (3, 4) and kind == "slow" and not self._lead_slow_tilt(i):
                kind = "stuck"   # too slow to lead: held as a stuck tilt
            if not (i in (3, 4) and kind == "slow"):
                self.controller.fail_actuator(i, kind)
            f = self.fault_log.add_actuator(unit, inst, kind, frame.time_us)
            if f is not None:
                self.new_faults.append(f)

    def _control(self, t: int, frame: SensorFrame, nav: NavState, ref: Reference,
                 measured: ActuatorState | None = None) -> CoreOutput:
        """The guarded control step: an exception or a non-finite command holds the last good
        command (the trim before any), counted; the controller is not ok while held."""
        try:
            imu = frame.imu if not self.imu_check.failed or self._imu is None else self._imu
            ctrl = self.controller.update(nav, imu.gyro_B, imu.accel_B, ref, measured)
            c = ctrl.cmd
            w1, tl, w3, a1, a3 = float(c[0]), float(c[1]), float(c[2]), float(c[3]), float(c[4])
            b1, b2, b3 = float(c[5]), float(c[6]), float(c[7])
            if self.actuator_faults.correction:
                w1, tl, w3, a1, a3, b1, b2, b3 = self._corrected((w1, tl, w3, a1, a3, b1, b2, b3))
            if self._lead and measured is not None:
                a1, a3 = self._led(a1, a3, measured)
            good = ctrl.valid and math.isfinite(w1 + tl + w3 + a1 + a3 + b1 + b2 + b3)
        except Exception as exc:  # noqa: BLE001 - the controller boundary: nothing escapes a step
            self.control_faults += 1
            if not self.control_fault:
                self.control_fault = f"{type(exc).__name__}: {exc}"
            ctrl, good = None, False
        if good:
            cmd = ActuatorCommand(t, w1, tl, w3, a1, a3, True, b1, b2, b3)
            self._last_good = cmd
            self._holding = False
            self.tracking = self._failure_detector(nav, ctrl, ref)
        else:
            self.control_held += 1
            self._holding = True
            h = self._last_good if self._last_good is not None else self._hold(t)
            cmd = ActuatorCommand(t, h.w1, h.tail, h.w3, h.a1, h.a3, True, h.b1, h.b2, h.b3)
        return CoreOutput(cmd=cmd, nav=nav, control=ctrl, aligned=True)

    def _lead_slow_tilt(self, i: int) -> bool:
        """Fly tilt ``i`` (3 or 4), found slow, with its identified lag taken out of its command
        (design.md §5.4): from now on it is commanded k = g / ĝ times as far from where it is
        measured as the allocation wants it to go (g the model's one-step gain, ĝ = 1 −
        e^(−dt/τ̂) its own), so it moves as a healthy one would; the model keeps the airframe's
        servo time constant, which the led tilt then has, and no longer takes the pooled
        identification, which the slow tilt spoilt. False (it is then held as a stuck one, with the
        actuator failsafe) if τ̂ is not finite or k would exceed :data:`LEAD_MAX`."""
        det = self.actuator_faults
        tau = det.tau_slow.get(i, math.inf)
        g_slow = 1.0 - math.exp(-self.dt_s / tau) if math.isfinite(tau) and tau > 0.0 else 0.0
        if not g_slow > 0.0 or det.gain[i] / g_slow > LEAD_MAX:
            return False
        self._lead[i] = det.gain[i] / g_slow
        self.controller.slow_tilts.add(i)
        am = self.controller.actuators
        am.set_time_constants(am.motor_tau, self.airframe.servo_tau)
        return True

    def _led(self, a1: float, a3: float, measured: ActuatorState) -> tuple[float, float]:
        """The normalised tilt commands with a slow tilt's lag taken out (:meth:`_lead_slow_tilt`):
        α_cmd = α_meas + k (α_wanted − α_meas), clipped to the range."""
        tm, out = self.airframe.tilt_max, [a1, a3]
        for j, (i, m) in enumerate(((3, measured.alpha1), (4, measured.alpha3))):
            k = self._lead.get(i)
            if k is not None:
                x = (m + (out[j] * tm - m) * k) / tm
                out[j] = -1.0 if x < -1.0 else 1.0 if x > 1.0 else x
        return out[0], out[1]

    def _corrected(self, cmd: tuple) -> list[float]:
        """The normalised command with each wrong actuator's fitted error taken out (design.md
        §5.4): a rotor that settles at k times its command is commanded 1/k times the speed
        wanted, a tilt or a pitch that settles b off is commanded b less (clipped to the range)."""
        out = list(cmd)
        a = self.airframe
        sm, st = self._dbeta_scale
        scale = (a.omega_main_max, a.omega_tail_max, a.omega_main_max, a.tilt_max, a.tilt_max, sm, st, sm)
        for i, v in self.actuator_faults.correction.items():
            if self.actuator_faults.failed.get(i) != "wrong":
                continue
            x = out[i] / v if i < 3 else out[i] - v / scale[i]
            lo = 0.0 if i in (0, 2) else -1.0
            out[i] = lo if x < lo else 1.0 if x > 1.0 else x
        return out

    def _measured_actuators(self, frame: SensorFrame) -> ActuatorState | None:
        """The frame's actuator measurement if it is at most NI_ACT_FB_TMO old and within the
        airframe's limits, else None (design.md §4.2). The controller identifies the actuator
        time constants from it (NI_ACT_ID) and, with NI_ACT_FB = 1, flies INDI on it; a step
        of NI_ACT_FB = 1 without one is a fallback to the model, counted."""
        s = frame.actuators
        fresh = None
        if s is not None and 0 <= frame.time_us - s.time_us <= self.controller.gains.act_fb_timeout_s * 1e6:
            a, st = self.airframe, s.state
            w_max, tail_max, tilt = 2.0 * a.omega_main_max, 2.0 * a.omega_tail_max, a.tilt_max + 0.1
            if (abs(st.omega1) <= w_max and abs(st.omega3) <= w_max and abs(st.omega2) <= tail_max
                    and abs(st.alpha1) <= tilt and abs(st.alpha3) <= tilt):
                fresh = st
        if not self.controller.gains.act_feedback:
            self.act_source = None
        elif fresh is None:
            self.act_fallbacks += 1
            self.act_source = "fallback"
        else:
            self.act_source = "measured"
        return fresh

    def step(self, frame: SensorFrame, ref: Reference | None, armed: bool) -> CoreOutput:
        """:meth:`estimate` then :meth:`control` (the in-process loop's whole step)."""
        return self.control(frame, self.estimate(frame), ref, armed)

    def _failure_detector(self, nav: NavState, ctrl: ControlOutput, ref: Reference) -> str:
        """'' while the controller tracks; else what it failed to track last (design.md §5.2):
        a leaky timer, up by dt beyond a bound, down by dt/4 within, trips at FD_FAIL_T."""
        r_max, p_max, pos_max, t_max = self._fd
        e = nav.euler
        why = ""
        if r_max > 0.0 and abs(math.remainder(e[0] - ctrl.phi_d, math.tau)) > r_max:
            why = "roll error"
        elif p_max > 0.0 and abs(math.remainder(e[1] - ctrl.theta_d, math.tau)) > p_max:
            why = "pitch error"
        elif pos_max > 0.0:
            p, v, r, vr = nav.pos_W.tolist(), nav.vel_W.tolist(), ref.pos_W.tolist(), ref.vel_W.tolist()
            ex, ey, ez = p[0] - r[0], p[1] - r[1], p[2] - r[2]
            err = math.sqrt(ex * ex + ey * ey + ez * ez)
            # growing at more than pos_max per second: d|e|/dt = e·(v - v_ref) / |e|
            rate_x_err = ex * (v[0] - vr[0]) + ey * (v[1] - vr[1]) + ez * (v[2] - vr[2])
            if err > pos_max and rate_x_err > pos_max * err:
                why = "position error"
        if why:
            self._fd_bad_s += self.dt_s
            self._fd_why = why
        elif self._fd_bad_s > 0.0:
            self._fd_bad_s = max(0.0, self._fd_bad_s - 0.25 * self.dt_s)
        if self._fd_bad_s >= t_max:
            return self._fd_why
        return "" if self._fd_bad_s < 0.5 * t_max or not self.tracking else self.tracking

    @property
    def estimator_ok(self) -> bool:
        """Aligned, and (with EKF feedback) neither diverged nor starved."""
        if not self.aligned:
            return False
        if self.feedback == "truth":
            return True
        s = self.status()  # the flags of health(), without building the whole EkfHealth
        return not (s.diverged or s.starved) and self._nav_finite

    @property
    def estimate_usable(self) -> bool:
        """Whether the vehicle can still be flown (landed) on the estimate and the controller:
        finite, the EKF's divergence not of an attitude-destroying kind (UNUSABLE_REASONS), the
        controller producing commands. False: the estimator failsafe terminates (COM_EKF_TERM)."""
        if not self.controller_ok or not self._nav_finite:
            return False
        if self.feedback == "truth" or not self.aligned:
            return True
        return self.status().reason not in UNUSABLE_REASONS

    @property
    def failure_reason(self) -> str:
        """Why the core is unhealthy ('' if healthy): the EKF's reason, starvation, a
        non-finite estimate, or the controller holding its command. A non-finite estimate comes
        first: the controller holding on it is its consequence, not the cause."""
        if self.aligned and self.feedback != "truth" and not self._nav_finite:
            return "non-finite estimate"
        if self._holding:
            return "controller: command held" + (f" ({self.control_fault})" if self.control_fault else "")
        if self.tracking:
            return f"controller: {self.tracking} beyond its failure-detector bound"
        if not self.aligned:
            return "not aligned"
        if self.feedback == "truth":
            return ""
        if not self._nav_finite:
            return "non-finite estimate"
        s = self.status()
        return s.reason or ("fix starved" if s.starved_fix else "IMU starved" if s.starved_imu else "")

    def _hold(self, t: int) -> ActuatorCommand:
        h = self._hold_cmd
        if h is None:
            return ActuatorCommand(t, 0.0, 0.0, 0.0, 0.0, 0.0, False)
        return ActuatorCommand(t, h.w1, h.tail, h.w3, h.a1, h.a3, h.armed, h.b1, h.b2, h.b3)


def warm_up(airframe: Airframe, params: ParamStore, mag_field_W, dt_s: float) -> float:
    """Compile every numba kernel of the flight core before the process goes live.

    A fresh checkout has no numba cache: the first call of each compiled kernel (EKF models,
    the sigma-pi step, the bounded allocation) takes seconds, and a lockstep plant waiting
    on its actuator answer would take the silence for a lost autopilot. This flies a
    throwaway core for 1.5 s on synthetic samples at rest (alignment, EKF updates, the
    controller with the network on, one saturated allocation), then 0.8 s without the fix
    (the barometer fusion). Returns the wall time spent [s].
    """
    import time

    from autopilot.model.datatypes import BaroSample, ImuSample, MagSample, PositionFix, TruthState

    t0 = time.perf_counter()
    scratch = ParamStore(params.specs, None, persist=False)
    scratch.set("NI_NN_EN", 1)
    core = FlightCore(airframe, scratch, mag_field_W, dt_s, feedback="ekf")
    core.reset(ActuatorCommand(0, 0.0, 0.0, 0.0, 0.0, 0.0, False), ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0))
    g = airframe.gravity
    z3, q0 = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    ref = Reference(pos_W=np.array([0.0, 0.0, 1.0]), vel_W=z3, acc_W=z3)
    dt_us = int(round(dt_s * 1e6))
    mag_W = np.asarray(mag_field_W, dtype=float)
    for k in range(1, int(round(1.5 / dt_s)) + 1):
        t = k * dt_us
        truth = TruthState(t, z3, z3, q0, z3, z3)
        frame = SensorFrame(
            time_us=t,
            imu=ImuSample(t, z3.copy(), np.array([0.0, 0.0, g])),
            mag=MagSample(t, mag_W.copy()),
            baro=BaroSample(t, 0.0, 1013.25) if k % 2 else None,
            fix=PositionFix(t, z3.copy(), np.full(3, 1e-4)) if k % 2 == 0 else None,
            gps=None,
            truth=truth,
        )
        core.step(frame, ref, armed=True)
    # then 0.8 s without the fix: the barometer fusion kernel (only used when the fix is gone)
    n0 = int(round(1.5 / dt_s))
    for k in range(n0 + 1, n0 + int(round(0.8 / dt_s)) + 1):
        t = k * dt_us
        frame = SensorFrame(
            time_us=t,
            imu=ImuSample(t, z3.copy(), np.array([0.0, 0.0, g])),
            mag=MagSample(t, mag_W.copy()),
            baro=BaroSample(t, 0.0, 1013.25),
            fix=None,
            gps=None,
            truth=TruthState(t, z3, z3, q0, z3, z3),
        )
        core.step(frame, ref, armed=True)
    core.health()
    core.controller.allocator.allocate(np.array([5.0, 5.0, 5.0, 200.0, 200.0]))  # saturated path
    return time.perf_counter() - t0
