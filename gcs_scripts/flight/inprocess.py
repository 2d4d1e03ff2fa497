"""The in-process closed loop: the sitl plant and the autopilot core in one Python loop.

``navig8 fly CASE --in-process`` (design.md §7). It steps the plant and the flight
core at their real rates through the same code the two processes run
(:class:`sitl.plant.Plant` and :class:`autopilot.core.FlightCore`), with no sockets. It
serves tests, tuning and quick studies; the MAVLink flight (``navig8 fly CASE``) is the real
thing.

Scenario, as the paper's (design.md §4.7, §7): the vehicle starts hovering at the full-plant
trim at the path's start point. With EKF feedback it first aligns there for ``EKF_ALIGN_T``
seconds, holding the trim command with the wind not yet blowing (the trim is an exact
equilibrium of the noiseless dynamics, so the vehicle is at rest for the alignment); the
path clock and the wind start together when the alignment ends. Errors are scored over the
path only.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.commander.failsafe import FailsafeAction, FailsafeMonitor
from autopilot.core import FlightCore
from autopilot.fault_log import REANCHOR_ACTION
from autopilot.model import frames
from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, Airframe
from autopilot.model.datatypes import Reference
from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config
from autopilot.navigation.trajectory import make_trajectory
from autopilot.params.store import DEFAULT_VALUES_PATH, ParamStore
from gcs_scripts.analysis.outcome import flight_outcome, sample_diverged
from gcs_scripts.flight.failsafe_landing import fly_failsafe_to_ground
from sitl.faults import FaultSet, parse_faults
from sitl.perturb import hover_trim_or_explain, plant_setup
from sitl.plant import Plant

__all__ = ["InProcessResult", "fly_in_process", "HOVER_HEIGHT_M"]

#: Height of the path's origin above the ground [m] (the paper's path is relative to it).
HOVER_HEIGHT_M = 5.0


@dataclass
class InProcessResult:
    """Recorded flight (paper frames, SI) and its bookkeeping."""

    case: str
    feedback: str
    wind: str
    seed: int
    t: np.ndarray            # (N,) path time [s]
    pos: np.ndarray          # (N, 3) true position W
    vel: np.ndarray          # (N, 3)
    euler: np.ndarray        # (N, 3) true (phi, theta, psi)
    pos_d: np.ndarray        # (N, 3) desired position
    euler_d: np.ndarray      # (N, 3) (phi_d from the lateral loop, theta_d, psi_d)
    est_pos: np.ndarray      # (N, 3) feedback position (EKF or truth)
    est_euler: np.ndarray    # (N, 3)
    actuators: np.ndarray    # (N, 5) physical (omega1, omega2, omega3, alpha1, alpha3)
    commands: np.ndarray     # (N, 5) normalised channel values
    pitch: np.ndarray        # (N, 3) blade-pitch offsets β − β0 [rad] (design.md §3.8)
    pitch_cmd: np.ndarray    # (N, 3) normalised blade-pitch channels (b1, b2, b3)
    wind_vel: np.ndarray     # (N, 3) wind velocity W
    wind_force: np.ndarray   # (N, 3) wind force B
    v_ad: np.ndarray         # (N,) network output
    saturated: np.ndarray    # (N,) bool
    core_us: np.ndarray      # (N,) wall µs of each autopilot step (EKF + controller + allocation)
    plant_us: np.ndarray     # (N,) wall µs of each plant step (10 ms simulated)
    nees: np.ndarray         # (M,) EKF NEES (15 DOF) every ``nees_every`` steps (empty if off)
    est_err: np.ndarray      # (M, 15) EKF error state: truth minus estimate (pos, vel, att, bg, ba)
    sim_time_s: float
    wall_time_s: float
    plant: dict = field(default_factory=dict)       # the perturbation applied (sitl.perturb.describe)
    outcome: str = "ok"                             # ok | failsafe:<kind> | diverged | exception:<Type>
    #: failsafes [{kind, t_s, action}], diverged {t_s, reason}, error "Type: message", estimator {reason,
    #: horizon_s, fix_stale, resets, faults, singular, control_held} (EKF feedback, at the end)
    outcome_detail: dict = field(default_factory=dict)
    #: injected and detected failures [{unit, instance, type, t_s, detected_t_s, action}] (design.md §3.9)
    faults: list = field(default_factory=list)
    #: the first foot contact {t_s, vz_mps, position} (a failsafe landing, a fall, a path into the
    #: ground), None if the vehicle never reached the ground (design.md §7.1)
    touchdown: dict | None = None
    #: (M,) the EKF's heading 1σ [rad] beside ``est_err`` (Navig8EKF.heading_sd; empty if off)
    est_psi_sd: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


class _NoWind:
    """Zero wind, for the alignment phase."""

    def update(self, t_s, pos_W, vel_W, R_WB):
        z = np.zeros(3)
        return z, z


def _failsafe_action(trig, core: FlightCore, params: ParamStore) -> str:
    """The action the commander takes for ``trig`` (autopilot.commander.vehicle): its parameter's,
    or ``terminate`` for an estimator failure on an unusable estimate (COM_EKF_TERM, design.md §5.2)
    and for an actuator failure with a dead rotor (COM_ACT_TERM, §5.4)."""
    if (trig.condition == "estimator_failure" and not core.estimate_usable
            and int(params["COM_EKF_TERM"]) == 1 and trig.action is not FailsafeAction.NONE):
        return "terminate"
    if (trig.condition == "actuator_failure" and core.actuator_terminal
            and int(params["COM_ACT_TERM"]) == 1):
        return "terminate"
    return trig.action.name.lower()


def fly_in_process(case: str = "paper", wind: str = "paper", feedback: str = "ekf", seed: int = 1,
                   duration_s: float | None = None, params_path=DEFAULT_VALUES_PATH,
                   airframe_path=DEFAULT_AIRFRAME_PATH, sim_path=DEFAULT_SIM_PATH,
                   param_overrides: dict[str, float] | None = None,
                   noiseless: bool | None = None, nees_every: int = 0, theta_target_rad: float = 0.8,
                   distance_m: float = 2.0, plant: Sequence[str] = (),
                   sim_overrides: Sequence[str] = (), faults: Sequence[str] = (),
                   observer=None) -> InProcessResult:
    """Fly ``case`` in-process and record it.

    Parameters
    ----------
    case : trajectory name (``autopilot.navigation.trajectory``): paper, hover, sidestep, pitch-hover,
        climb-descent.
    wind : none | paper | paper-physical | dryden.
    feedback : ekf | truth.
    seed : seeds the plant's sensors and wind (same seed, same flight, bit for bit).
    duration_s : path time to fly (default: the trajectory's duration).
    param_overrides : parameter values set before the flight (never persisted).
    noiseless : force the sensors noiseless (default: noiseless with truth feedback, as the
        paper's MATLAB setting; noisy with the EKF).
    theta_target_rad, distance_m : the pitch-hover target and the sidestep/climb distance.
    nees_every : with EKF feedback, record the EKF's NEES and error state against the plant's
        truth (and its sensors' true biases), and its heading 1σ, every this many steps (0: off).
    plant : plant-only airframe changes, ``NAME=VALUE`` / ``NAME=xFACTOR`` (:mod:`sitl.perturb`),
        after the sim file's ``plant.changes``; the autopilot's airframe is never changed.
    sim_overrides : ``section.key=value`` settings of the plant's sim config (the autopilot side
        keeps the file's IMU rate and magnetic field, as the autopilot process does).
    faults : ``UNIT[:INSTANCE]=TYPE@T`` failures of the plant (:mod:`sitl.faults`), T on the path's
        clock (from the end of the alignment); listed in ``faults`` with what the autopilot made
        of them (design.md §3.9).
    observer : optional watcher of the flight (the viewer's :class:`gcs_scripts.view.feeds.InProcessFeed`,
        design.md §7.5): ``observer.due(t_s)``, then ``observer.step(t_s, truth, ref, phi_d,
        actuator_state)`` for the steps it wants, and ``observer.event(t_s, text)``; ``t_s`` is
        simulation time. It only reads: the flight is the same with or without it.

    A bad ``plant``/``sim_overrides`` spec is a :class:`ConfigError`; a perturbed plant with no
    hover trim a :class:`sitl.trim.TrimError` (both before the flight). During the flight nothing
    escapes: an exception ends it with ``outcome`` ``exception:<Type>`` (message in ``error``); a
    failsafe of the commander's monitor (:func:`_failsafe_monitor`) or a diverged truth state
    (:func:`gcs_scripts.analysis.outcome.diverged_at`) ends it at that step (design.md §7.1).
    """
    airframe = Airframe.from_yaml(airframe_path)
    sim = load_sim_config(sim_path)
    if noiseless is None:
        noiseless = feedback == "truth"
    sim["sensors"]["noiseless"] = bool(noiseless)
    setup = plant_setup(airframe, sim, plant, sim_overrides)
    fault_specs = parse_faults(faults)
    params = ParamStore.load(values_path=params_path, persist=False,
                             context={"LOOP_HZ": float(sim["link"]["imu_rate_hz"])})
    for problem in params.load_problems:
        print(f"warning: {problem}", file=sys.stderr)
    for name, value in (param_overrides or {}).items():
        params.set(name, value)
    traj = make_trajectory(case, np.array([0.0, 0.0, HOVER_HEIGHT_M]), tilt_max_rad=airframe.tilt_max,
                           theta_target_rad=theta_target_rad, distance_m=distance_m)
    duration_s = traj.duration_s if duration_s is None else float(duration_s)

    plant = Plant.from_sim(setup.airframe, setup.sim, wind, seed)
    ref0 = traj.reference(0.0)
    trim = hover_trim_or_explain(plant, setup, ref0.theta, ref0.psi)  # the plant's own trim
    plant.reset(plant.hover_trim_state(ref0.pos_W, ref0.theta, ref0.psi))
    dt = 1.0 / float(sim["link"]["imu_rate_hz"])
    mag_W = frames.w_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float))
    core = FlightCore(airframe, params, mag_W, dt, feedback=feedback)
    core.reset(trim.command, trim.actuators)

    monitor = FailsafeMonitor(params)  # the commander's failsafes on the inputs the loop has
    failsafes: list[str] = []
    failsafe_t: list[float] = []
    failsafe_act: list[str] = []
    diverged: tuple[float, str] | None = None
    error: BaseException | None = None

    n = int(round(duration_s / dt)) + 1
    # per-step records go to lists (appends are cheaper than numpy row writes); stacked after the loop
    keys = ("pos", "vel", "q", "pos_d", "euler_d", "est_pos", "est_euler", "wind_vel", "wind_force", "act",
            "cmds", "pcmds")
    lists: dict[str, list] = {k: [] for k in keys}
    (l_pos, l_vel, l_q, l_pos_d, l_euler_d, l_est_pos, l_est_euler, l_wind_vel, l_wind_force, l_act,
     l_cmds, l_pcmds) = (lists[k] for k in keys)
    v_ad = np.zeros(n)
    sat = np.zeros(n, dtype=bool)
    tt = np.zeros(n)
    core_us = np.zeros(n)
    plant_us = np.zeros(n)
    clock = time.perf_counter
    nees, est_err, psi_sd = [], [], []
    check_ekf = nees_every > 0 and feedback == "ekf"
    zero3 = (0.0, 0.0, 0.0)
    wall0 = time.perf_counter()
    acting = False
    t_offset = 0
    try:
        # --- alignment at the trim, no wind yet ------------------------------------------
        real_wind = plant.wind
        plant.wind = _NoWind()
        frame = plant.frame()
        guard = int(10.0 / dt)
        while not core.aligned:
            out = core.step(frame, None, armed=True)
            frame = plant.step(out.cmd)
            guard -= 1
            if guard <= 0:
                raise RuntimeError("estimator did not align within 10 s of simulated time")
        plant.wind = real_wind
        t_offset = plant.time_us
        if observer is not None:
            observer.event(t_offset * 1e-6, f"aligned, armed: {case} path starts (wind {wind}, "
                                             f"feedback {feedback}, seed {seed})")
        if fault_specs:
            plant.faults = FaultSet(fault_specs, seed, t0_us=t_offset)

        for k in range(n):
            t_path = (frame.time_us - t_offset) * 1e-6
            ref: Reference = traj.reference(t_path)
            c0 = clock()
            out = core.step(frame, ref, armed=True)
            core_us[k] = (clock() - c0) * 1e6
            tr = frame.truth
            tt[k] = t_path
            l_pos.append(tr.pos_W)
            l_vel.append(tr.vel_W)
            l_q.append(tr.q_WB)
            l_pos_d.append(ref.pos_W)
            ctrl = out.control
            l_euler_d.append((ctrl.phi_d if ctrl is not None else 0.0, ref.theta, ref.psi))
            nav = out.nav
            if nav is not None:
                l_est_pos.append(nav.pos_W)
                l_est_euler.append(nav.euler)
            else:
                l_est_pos.append(zero3)
                l_est_euler.append(zero3)
            l_act.append(plant.actuator_state)
            c = out.cmd
            l_cmds.append((c.w1, c.tail, c.w3, c.a1, c.a3))
            l_pcmds.append((c.b1, c.b2, c.b3))
            l_wind_vel.append(plant.wind_velocity_W)
            l_wind_force.append(plant.wind_force_B)
            if ctrl is not None:
                v_ad[k] = ctrl.v_ad
                sat[k] = ctrl.saturated
            if check_ekf and k % nees_every == 0:
                args = (tr.pos_W, tr.vel_W, tr.q_WB, plant.sensors.gyro_bias, plant.sensors.accel_bias)
                nees.append(core.ekf.nees(*args))
                est_err.append(core.ekf.error_state(*args))
                psi_sd.append(core.ekf.heading_sd())
            if observer is not None and observer.due(frame.time_us * 1e-6):
                observer.step(frame.time_us * 1e-6, tr, ref, ctrl.phi_d if ctrl is not None else math.nan,
                              plant.actuator_state)
            why = sample_diverged(tr.pos_W, tr.q_WB, ref.pos_W)
            if why is not None:
                diverged = (t_path, why)
                if observer is not None:
                    observer.event(frame.time_us * 1e-6, f"diverged: {why}")
                break
            acting = False
            for trig in monitor.check(frame.time_us, None, False, None, True, core.estimator_ok,
                                      None if nav is None else nav.pos_W, 1.0, core.controller_ok,
                                      core.actuator_ok):
                failsafes.append(trig.condition)
                failsafe_t.append(t_path)
                failsafe_act.append(_failsafe_action(trig, core, params))
                if observer is not None:
                    observer.event(frame.time_us * 1e-6, f"Failsafe: {trig.condition} -> {failsafe_act[-1]}")
                acting = acting or failsafe_act[-1] != "none"
            if acting:  # the commander would take over here (land, hold, disarm): the path ends
                act_frame, act_psi = frame, ref.psi
                break
            c0 = clock()
            frame = plant.step(out.cmd)
            plant_us[k] = (clock() - c0) * 1e6
    except Exception as exc:  # noqa: BLE001 - a flight's failure is its outcome, never a traceback
        error = exc
        if observer is not None:
            observer.event(plant.time_us * 1e-6, f"exception: {type(exc).__name__}: {exc}")
    touchdown = None
    if diverged is not None and diverged[1] == "ground contact during the path":
        tr = frame.truth  # (the path's last sample in the air is not kept: this one's speed)
        q = tr.q_WB
        r22 = 1.0 - 2.0 * (float(q[1]) ** 2 + float(q[2]) ** 2)
        touchdown = {"t_s": diverged[0], "vz_mps": float(tr.vel_W[2]),
                     "position": [float(v) for v in tr.pos_W],
                     "tilt_deg": math.degrees(math.acos(max(-1.0, min(1.0, r22))))}
    elif acting and error is None:
        action = next(a for a, f in zip(failsafe_act, failsafes, strict=True) if a != "none")
        try:  # what the commander would fly, down to the ground (design.md §7.1)
            landing = fly_failsafe_to_ground(plant, core, act_frame, action, params, t_offset, act_psi)
        except Exception as exc:  # noqa: BLE001 - as in the flight
            landing = {"touchdown": None, "why": f"{type(exc).__name__}: {exc}"}
        touchdown = landing["touchdown"]
        if touchdown is None:
            detail_landing = landing["why"]
    full = min(len(lst) for lst in lists.values()) == n and diverged is None and error is None and not acting
    n = min(len(lst) for lst in lists.values())  # the steps recorded whole (all unless it ended early)
    for lst in lists.values():
        del lst[n:]
    tt, v_ad, sat, core_us, plant_us = tt[:n], v_ad[:n], sat[:n], core_us[:n], plant_us[:n]
    rec = {k: np.array(lists[k], dtype=float).reshape(n, 3) for k in ("pos", "vel", "pos_d", "euler_d",
                                                                      "est_pos", "est_euler", "wind_vel",
                                                                      "wind_force")}
    # (from float lists: the same arithmetic as on the arrays' numpy scalars, much cheaper)
    rec["euler"] = np.array([frames.euler_from_quat(q.tolist()) for q in l_q], dtype=float).reshape(n, 3)
    act = np.array([(a.omega1, a.omega2, a.omega3, a.alpha1, a.alpha3) for a in l_act],
                   dtype=float).reshape(n, 5)
    cmds = np.array(l_cmds, dtype=float).reshape(n, 5)
    pitch = np.array([(a.dbeta1, a.dbeta2, a.dbeta3) for a in l_act], dtype=float).reshape(n, 3)
    pcmds = np.array(l_pcmds, dtype=float).reshape(n, 3)
    wall = time.perf_counter() - wall0
    detail: dict = {"failsafes": [{"kind": f, "t_s": t, "action": a}
                                  for f, t, a in zip(failsafes, failsafe_t, failsafe_act, strict=True)]}
    if feedback == "ekf" and core.aligned:
        h = core.health()
        detail["estimator"] = {"reason": h.diverged_reason or ("starved" if h.starved else ""),
                               "horizon_s": h.horizon_s, "fix_stale": h.fix.stale, "resets": h.resets,
                               "faults": h.faults, "singular": h.fix.singular + h.mag.singular
                               + h.baro.singular, "control_held": core.control_held}
    if diverged is not None:
        detail["diverged"] = {"t_s": diverged[0], "reason": diverged[1]}
    if acting and touchdown is None and error is None:
        detail["landing"] = detail_landing
    fault_list = fault_records(plant.faults.started if plant.faults else [], core.fault_log.faults,
                               t_offset if core.aligned else 0, detail["failsafes"])
    if error is not None:
        detail["error"] = f"{type(error).__name__}: {error}"
    return InProcessResult(case=case, feedback=feedback, wind=wind, seed=seed, t=tt, actuators=act,
                           commands=cmds, pitch=pitch, pitch_cmd=pcmds, v_ad=v_ad, saturated=sat,
                           core_us=core_us, plant_us=plant_us,
                           nees=np.array(nees), est_err=np.array(est_err).reshape(-1, 15),
                           est_psi_sd=np.array(psi_sd),
                           sim_time_s=duration_s if full else (max(float(tt[-1]), 0.0) if n else 0.0),
                           wall_time_s=wall, plant=setup.description(),
                           outcome=flight_outcome(failsafes, diverged is not None, error),
                           outcome_detail=detail, faults=fault_list, touchdown=touchdown, **rec)


def fault_records(injected, detected, t0_us: int, failsafes: list) -> list[dict]:
    """The flight JSON's ``faults`` (design.md §3.9): every failure that started, with when and
    how the flight software found it (``detected_t_s`` None: never; the first detection of its
    unit and instance at or after its start), and every detection that matches none (a false
    alarm: ``t_s`` None). Times on the path's clock [s]; a failure the
    autopilot met with a failsafe (a lost fix, a dead rotor) has that failsafe's action; a lost
    fix the estimator recovered from without one says so."""
    out, used = [], set()
    for spec in injected:
        rec = {**spec.as_dict(), "detected_t_s": None, "action": "none"}
        for i, d in enumerate(detected):
            # its unit and instance, found at or after it started (before: the unit's false alarm);
            # the type listed is the one injected (a slow IMU part's TIMEOUT reads back as off)
            if (i not in used and d.unit == spec.unit and d.instance == spec.instance
                    and d.detected_us - t0_us >= round(spec.t_s * 1e6)):
                used.add(i)
                rec["detected_t_s"] = (d.detected_us - t0_us) * 1e-6
                rec["action"] = d.action
                dead = d.unit == "motor" and d.type == "off"
                if d.action == REANCHOR_ACTION:
                    pass                      # the fix's frame re-anchored: fused on (design.md §5.3)
                elif (spec.unit in ("vio", "gyro", "accel") or dead) and failsafes:
                    rec["action"] = f"failsafe {failsafes[0]['kind']}: {failsafes[0]['action']}"
                    if dead:
                        rec["action"] = "beyond the airframe: " + rec["action"]
                elif spec.unit in ("vio", "gyro", "accel") and d.type != "wrong":
                    rec["action"] = "reported; the estimator recovered (no failsafe)"
                break
        out.append(rec)
    for i, d in enumerate(detected):
        if i not in used:
            out.append({"unit": d.unit, "instance": d.instance, "type": d.type, "t_s": None,
                        "detected_t_s": (d.detected_us - t0_us) * 1e-6, "action": d.action})
    return out


def default_out_dir() -> Path:
    return Path("out")
