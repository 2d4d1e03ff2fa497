"""Flying a reference case over MAVLink offboard: the code every manoeuvre script shares.

:func:`fly_reference` streams time-tagged offboard setpoints for a reference (a function of
time giving :class:`autopilot.datatypes.Reference` in the paper frames) **ahead of the
vehicle clock**: each setpoint carries the ``time_boot_ms`` at which it applies, and the
stream stays ``lead_s`` of vehicle time ahead of the latest ``time_boot_ms`` heard. The
autopilot queues and applies each one at its time (DESIGN §6.2), so the flight is the same
at any simulation speed as long as the script keeps ahead.

:func:`fly_case` is the whole flight card: wait for the vehicle, arm (retrying while the
pre-arm checks still fail), take off to the hover height, enter OFFBOARD holding position,
move to the case's start point by a minimum-jerk transfer and settle, fly the case, land and
wait for the auto-disarm. The path clock (path time 0) is the returned ``path_start_ms``.

The conversion to MAVLink happens here and only here (DESIGN §2): NED position, velocity
and acceleration, yaw about down (ψ_NED = −ψ), MAVLink pitch (θ_FRD = −θ).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot import frames
from autopilot.datatypes import Reference
from autopilot.trajectory import Trajectory, min_jerk
from gcs_scripts.client.vehicle import CommandFailed, Vehicle, WaitTimeout

__all__ = [
    "FlightAborted",
    "wait_stream",
    "NedSetpoint",
    "FlightPlan",
    "FlightTimes",
    "SetpointStream",
    "fly_reference",
    "fly_case",
    "setpoint_ned",
    "transfer_reference",
    "hold_reference",
    "arm_when_ready",
]

ReferenceFn = Callable[[float], Reference]


@dataclass(frozen=True)
class FlightPlan:
    """How :func:`fly_case` flies a case.

    hover_height_m : take-off height above home [m] (the case's origin is (0, 0, h) in W).
    transfer_s : duration of the minimum-jerk move from the hover point to the case start [s].
    settle_s : hold at the case start before the path clock starts [s].
    lead_s : how far ahead of the vehicle clock setpoints are sent [s, vehicle time].
    refill_s : the stream is topped up to ``lead_s`` once it has run down by this much [s, vehicle
        time], in one burst of datagrams (:meth:`gcs_scripts.client.vehicle.Vehicle.batched`); 0 sends
        each setpoint as soon as the lead allows.
    rate_hz : setpoint rate [Hz] (the autopilot's control rate is the natural choice).
    send_pitch : also send the body pitch setpoint (SET_ATTITUDE_TARGET).
    land : land and wait for the disarm at the end.
    takeoff_s : vehicle time from the take-off command to the switch to OFFBOARD [s] (the climb
        to hover_height_m at MPC_TKO_SPEED, 1 m/s by default, plus a settle).
    start_grid_s : the path starts at a vehicle time that is a whole multiple of this [s]
        (the settle is stretched to it), so the plant's time-driven inputs (wind gusts and
        azimuth steps, sensor noise) meet the path at the same phase whatever the vehicle time
        the mode changes happened to land at; 0 disables.
    """

    hover_height_m: float = 5.0
    transfer_s: float = 8.0
    settle_s: float = 5.0
    lead_s: float = 2.0
    refill_s: float = 0.1
    rate_hz: float = 100.0
    send_pitch: bool = True
    land: bool = True
    start_grid_s: float = 10.0
    takeoff_s: float = 10.0


@dataclass(frozen=True)
class FlightTimes:
    """Vehicle times (``time_boot_ms``) of the flight's phases."""

    offboard_ms: int
    path_start_ms: int
    path_end_ms: int
    late_setpoints: int = 0  # sent at or after their own time: the script fell behind the vehicle


@dataclass(frozen=True)
class NedSetpoint:
    """One offboard setpoint as MAVLink carries it: NED [m, m/s, m/s²], yaw about down and
    MAVLink (nose-up) pitch [rad], with their rates [rad/s]."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: float
    yaw_rate: float
    pitch: float
    pitch_rate: float


def setpoint_ned(ref: Reference) -> NedSetpoint:
    """The MAVLink setpoint of a paper-frame reference (DESIGN §2: ψ_NED = −ψ, θ_FRD = −θ).

    The body pitch rate stands for θ̇: roll is near zero on these paths (q = θ̇ cos φ + ...).
    """
    _, pitch, yaw = frames.euler_ned_from_w(0.0, ref.theta, ref.psi)
    return NedSetpoint(
        frames.ned_from_w(ref.pos_W),
        frames.ned_from_w(ref.vel_W),
        frames.ned_from_w(ref.acc_W),
        yaw,
        -ref.psi_dot,
        pitch,
        -ref.theta_dot,
    )


def hold_reference(pos_W, psi: float = 0.0, theta: float = 0.0) -> ReferenceFn:
    """A reference holding one pose."""
    p = np.asarray(pos_W, dtype=float).copy()
    z = np.zeros(3)
    return lambda _t: Reference(pos_W=p, vel_W=z, acc_W=z, theta=theta, psi=psi)


def transfer_reference(from_pos_W, from_psi: float, to: Reference, move_s: float) -> ReferenceFn:
    """Minimum-jerk move from a resting pose to the (resting-pose part of) reference ``to``.

    Position, ψ and θ blend together over ``move_s``; the velocity and acceleration are the
    blend's exact derivatives, so the vehicle arrives at rest at ``to.pos_W``.
    """
    p0 = np.asarray(from_pos_W, dtype=float)
    dp = np.asarray(to.pos_W, dtype=float) - p0
    dpsi = math.remainder(to.psi - from_psi, 2 * math.pi)

    def fn(t: float) -> Reference:
        s, sd, sdd = min_jerk(t, 0.0, move_s)
        return Reference(
            pos_W=p0 + s * dp,
            vel_W=sd * dp,
            acc_W=sdd * dp,
            theta=s * to.theta,
            theta_dot=sd * to.theta,
            theta_ddot=sdd * to.theta,
            psi=from_psi + s * dpsi,
            psi_dot=sd * dpsi,
            psi_ddot=sdd * dpsi,
        )

    return fn


class SetpointStream:
    """A schedule of offboard setpoints, sent ``lead_s`` ahead of the vehicle clock on every pump.

    Attached to a :class:`Vehicle` as a pump hook, so the stream keeps flowing through every
    wait (mode changes, commands). Segments are appended back to back on a fixed grid of
    ``1000 / rate_hz`` ms; past the last segment the stream holds the last segment's final
    pose (zero velocity and acceleration), so it never runs dry while the script waits.

    Parameters
    ----------
    vehicle : the vehicle to stream to.
    start_ms : vehicle time of the first setpoint [ms].
    first : the first segment's reference (t from 0), held until another is appended.
    lead_s, refill_s, rate_hz, send_pitch : see :class:`FlightPlan`.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        start_ms: int,
        first: ReferenceFn,
        *,
        lead_s: float,
        rate_hz: float,
        send_pitch: bool,
        refill_s: float = 0.0,
    ):
        if rate_hz <= 0 or lead_s < 0 or not 0 <= refill_s <= lead_s:
            raise ValueError("rate_hz must be > 0 and 0 <= refill_s <= lead_s")
        self.vehicle = vehicle
        self.period_ms = 1000.0 / rate_hz
        self.lead_ms = lead_s * 1000.0
        self.refill_ms = refill_s * 1000.0
        self.send_pitch = send_pitch
        self.origin_ms = int(start_ms)
        self.k = 0  # next grid index to send
        # segments: (first grid index, duration in grid steps or None = open-ended, reference)
        self.segments: list[tuple[int, int | None, ReferenceFn]] = [(0, None, first)]
        self.sent = 0
        self.late = 0  # setpoints sent when their time had already come (the stream fell behind)
        self.holds: list[int] = []  # planned hold points [ms]: nothing is sent past the first
        vehicle.pump_hooks.append(self.send_due)

    def hold_at(self, t_ms: int) -> None:
        """Plan a hold: send nothing later than ``t_ms`` until :meth:`release` (``t_ms``).

        The autopilot executes the commands a scheduling ground station sends at the end of
        its schedule, holding its clock there (autopilot.app ``_defer``), so a command sent
        while the stream is held at a planned time takes effect on the same step at any
        simulation speed and load. Plan the hold before the stream reaches it.
        """
        if t_ms < self.time_ms(self.k):
            raise ValueError(f"hold at {t_ms} ms is already streamed past ({self.time_ms(self.k)} ms)")
        self.holds.append(int(t_ms))
        self.holds.sort()

    def release(self, t_ms: int) -> None:
        """Let the stream go on past the hold at ``t_ms``."""
        self.holds.remove(int(t_ms))

    def fill_to_hold(self) -> None:
        """Send everything up to the first hold now (whatever the lead), so the schedule
        ends exactly there before a command is sent."""
        if self.holds:
            self._send_until(self.holds[0], None)

    def time_ms(self, k: int) -> int:
        """Vehicle time of grid index k [ms]."""
        return self.origin_ms + int(round(k * self.period_ms))

    def append(self, reference_at: ReferenceFn, duration_s: float) -> tuple[int, int]:
        """Schedule ``reference_at(t)``, t in [0, duration_s], right after what is already sent.

        Returns its (start, end) vehicle times [ms]. The open-ended hold of the previous
        segment is cut at the first unsent grid point.
        """
        k0 = max(self.k, self._last_fixed_end())
        steps = int(math.floor(duration_s * 1000.0 / self.period_ms + 1e-9))
        k_prev, n_prev, ref_prev = self.segments[-1]
        if n_prev is None:  # cut the open-ended hold just before k0
            self.segments[-1] = (k_prev, k0 - 1 - k_prev, ref_prev)
        self.segments.append((k0, steps, reference_at))
        return self.time_ms(k0), self.time_ms(k0 + steps)

    def _last_fixed_end(self) -> int:
        k, n, _ = self.segments[-1]
        return k + 1 if n is None else k + n + 1

    def _reference(self, k: int) -> Reference:
        for k0, n, ref in reversed(self.segments):
            if k >= k0:
                if n is not None and k > k0 + n:
                    end = ref(n * self.period_ms / 1000.0)  # past a fixed segment's end: hold its end pose
                    return hold_reference(end.pos_W, end.psi, end.theta)(0.0)
                return ref((k - k0) * self.period_ms / 1000.0)
        raise AssertionError("grid index before the stream start")

    def send_due(self) -> None:
        """The pump hook: once the stream has run down to ``lead_s - refill_s`` ahead of the
        vehicle clock (or a hold is in reach), send every setpoint due within the lead, never
        past a hold, in one burst."""
        now_ms = self.vehicle.time_boot_ms
        if now_ms is None:
            return
        nxt = self.time_ms(self.k)
        limit = now_ms + self.lead_ms
        if self.holds and self.holds[0] <= limit:
            limit = self.holds[0]
        elif nxt > limit - self.refill_ms:
            return  # still more than lead - refill ahead
        if nxt <= limit:
            self._send_until(limit, now_ms)

    def _send_until(self, limit_ms: float, now_ms: int | None) -> None:
        with self.vehicle.batched():
            self._send_each(limit_ms, now_ms)

    def _send_each(self, limit_ms: float, now_ms: int | None) -> None:
        while self.time_ms(self.k) <= limit_ms:
            if now_ms is not None and self.time_ms(self.k) <= now_ms:
                self.late += 1
            sp = setpoint_ned(self._reference(self.k))
            self.vehicle.send_position_target(
                self.time_ms(self.k),
                sp.pos,
                sp.vel,
                sp.acc,
                sp.yaw,
                yaw_rate_rad_s=sp.yaw_rate,
                pitch_rad=sp.pitch if self.send_pitch else None,
                pitch_rate_rad_s=sp.pitch_rate if self.send_pitch else None,
            )
            self.k += 1
            self.sent += 1

    def close(self) -> None:
        """Stop streaming (detach from the vehicle)."""
        if self.send_due in self.vehicle.pump_hooks:
            self.vehicle.pump_hooks.remove(self.send_due)


class FlightAborted(RuntimeError):
    """The vehicle left the flight the script was flying (disarmed, or a failsafe changed the mode)."""


def wait_stream(
    vehicle: Vehicle,
    start_ms: int,
    end_ms: int,
    *,
    description: str,
    progress_every_s: float = 10.0,
    mode: str | None = "OFFBOARD",
) -> None:
    """Pump (so the stream flows) until the vehicle clock reaches ``end_ms``; report progress
    every ``progress_every_s`` of vehicle time from ``start_ms``.

    Raises
    ------
    FlightAborted
        If the vehicle disarms or leaves ``mode`` (a failsafe) meanwhile: the rest of the
        schedule would not be flown, so scoring it would be meaningless.
    WaitTimeout
        If the vehicle clock stalls (link or plant lost) while streaming.
    """
    next_report = [0.0]
    duration_s = (end_ms - start_ms) / 1000.0

    def getter():
        vehicle.pump()
        if not vehicle.armed:
            raise FlightAborted(
                f"{description}: the vehicle disarmed ({'; '.join(vehicle.statustexts[-3:])})"
            )
        if mode is not None and vehicle.mode != mode:
            raise FlightAborted(
                f"{description}: the vehicle left {mode} for {vehicle.mode} "
                f"({'; '.join(vehicle.statustexts[-3:])})"
            )
        now_ms = vehicle.time_boot_ms or 0
        t_rel = (now_ms - start_ms) / 1000.0
        if vehicle.progress is not None and t_rel >= next_report[0]:
            next_report[0] += progress_every_s
            vehicle.progress(f"{description}: t = {t_rel:6.1f} / {duration_s:g} s")
        return now_ms

    # vehicle-time budget: up to the end plus a margin; a stall raises much sooner
    budget = (end_ms - (vehicle.time_boot_ms or start_ms)) / 1000.0 + 30.0
    vehicle.wait(
        getter, lambda now: now >= end_ms, timeout_s=max(budget, 1.0), description=description, quiet=True
    )


def fly_reference(
    vehicle: Vehicle,
    stream: SetpointStream,
    reference_at: ReferenceFn,
    duration_s: float,
    *,
    description: str = "reference",
    progress_every_s: float = 10.0,
) -> tuple[int, int]:
    """Append ``reference_at`` (t in [0, duration_s]) to the stream and wait until the vehicle
    clock passes its end. Returns the segment's (start, end) vehicle times [ms]."""
    start_ms, end_ms = stream.append(reference_at, duration_s)
    wait_stream(vehicle, start_ms, end_ms, description=description, progress_every_s=progress_every_s)
    return start_ms, end_ms


#: Modes a landed vehicle may be left in that refuse arming (after an auto-land, an RTL).
_NO_ARM_MODES = ("LAND", "RTL")


def arm_when_ready(vehicle: Vehicle, timeout_s: float) -> None:
    """Arm, re-trying while the vehicle refuses (pre-arm checks such as estimator alignment).

    A vehicle left in LAND or RTL by a previous flight is first switched to LOITER (hold).
    """
    t_end = vehicle.clock.now() + timeout_s
    if vehicle.mode in _NO_ARM_MODES:
        vehicle.change_mode("LOITER", timeout_s=timeout_s)
    while True:
        try:
            vehicle.arm(timeout_s=max(1.0, min(5.0, t_end - vehicle.clock.now())))
            return
        except (CommandFailed, WaitTimeout):
            if vehicle.clock.now() >= t_end:
                raise
            vehicle.wait_vehicle_time(1.0, reason="pre-arm checks to pass before arming again")


def fly_case(
    vehicle: Vehicle, trajectory: Trajectory, plan: FlightPlan, *, timeout_s: float = 60.0
) -> FlightTimes:
    """Fly one reference case end to end (see the module docstring); return the phase times.

    ``trajectory`` must be built about the origin (0, 0, plan.hover_height_m) in W, e.g.
    ``make_trajectory(case, (0, 0, h))``. ``timeout_s`` bounds each non-streaming wait.

    Deterministic by construction: the setpoint stream starts on the ground on a
    ``start_grid_s`` grid, and every command (arm, take-off, OFFBOARD, land) is sent while
    the stream is held at a planned vehicle time, where the autopilot executes it (it defers
    a scheduling ground station's commands to the end of its schedule and holds its clock
    there). Nothing the script observes feeds back into what it sends, so the flight is the
    same, bit for bit, at any simulation speed and machine load.
    """
    h = plan.hover_height_m
    if vehicle.mode in _NO_ARM_MODES:
        vehicle.change_mode("LOITER", timeout_s=timeout_s)
    period_ms = 1000.0 / plan.rate_hz
    grid_ms = max(1, int(round(plan.start_grid_s * 1000.0)))
    now_ms = vehicle.time_boot_ms or 0
    origin_ms = int(math.ceil((now_ms + plan.lead_s * 1000.0 + period_ms) / grid_ms) * grid_ms)
    hover = np.array([0.0, 0.0, h])
    stream = SetpointStream(
        vehicle,
        origin_ms,
        hold_reference(hover, 0.0),
        lead_s=plan.lead_s,
        refill_s=min(plan.refill_s, plan.lead_s),
        rate_hz=plan.rate_hz,
        send_pitch=plan.send_pitch,
    )
    try:
        t_ms = _arm_at(vehicle, stream, origin_ms + 1000, timeout_s)

        def disarm_guard() -> None:  # any wait from here to the landing aborts if the vehicle disarms
            if not vehicle.armed:
                raise FlightAborted(f"the vehicle disarmed in flight ({'; '.join(vehicle.statustexts[-3:])})")

        vehicle.pump_hooks.append(disarm_guard)
        try:
            times = _fly_armed(vehicle, stream, trajectory, plan, t_ms, timeout_s)
        finally:
            vehicle.pump_hooks.remove(disarm_guard)
    finally:
        stream.close()
    if stream.late and vehicle.progress is not None:
        vehicle.progress(
            f"WARNING: {stream.late} setpoints went out at or after their time (the script fell "
            f"behind the vehicle clock); raise the lead for a speed-independent flight"
        )
    if plan.land:
        vehicle.wait_landed(timeout_s=timeout_s + 2 * h)
        vehicle.wait_disarmed(timeout_s=timeout_s)
    return FlightTimes(
        offboard_ms=times.offboard_ms,
        path_start_ms=times.path_start_ms,
        path_end_ms=times.path_end_ms,
        late_setpoints=stream.late,
    )


def command_at(
    stream: SetpointStream, t_ms: int, command: Callable[[float], object], next_hold_ms: int | None = None
):
    """Send ``command(timeout_s)`` (a command and its acknowledgement) with the stream held at
    ``t_ms`` (planned with :meth:`SetpointStream.hold_at`), so it takes effect at that vehicle
    time; its timeout covers the vehicle time left until the hold. Plan ``next_hold_ms``
    before the stream is released."""
    stream.fill_to_hold()
    now_ms = stream.vehicle.time_boot_ms or 0
    timeout_s = max(0.0, (t_ms - now_ms) / 1000.0) + 5.0
    try:
        return command(timeout_s)
    finally:
        if next_hold_ms is not None:
            stream.hold_at(next_hold_ms)
        stream.release(t_ms)


def _arm_at(vehicle: Vehicle, stream: SetpointStream, t_ms: int, timeout_s: float) -> int:
    """Arm at the planned time ``t_ms``; while the vehicle refuses (pre-arm checks), try again
    1 s of vehicle time later. Returns the vehicle time it armed at [ms]."""
    stream.hold_at(t_ms)
    t_end = t_ms + int(timeout_s * 1000.0)
    while True:
        stream.fill_to_hold()
        try:
            vehicle.arm(timeout_s=max(0.0, (t_ms - (vehicle.time_boot_ms or 0)) / 1000.0) + 5.0)
            return t_ms
        except CommandFailed:
            if t_ms >= t_end:
                stream.release(t_ms)
                raise
            stream.hold_at(t_ms + 1000)
            stream.release(t_ms)
            t_ms += 1000


def _fly_armed(
    vehicle: Vehicle,
    stream: SetpointStream,
    trajectory: Trajectory,
    plan: FlightPlan,
    armed_ms: int,
    timeout_s: float,
) -> FlightTimes:
    """fly_case from the take-off to the landing command, every command at a planned time."""
    h = plan.hover_height_m
    period_ms = 1000.0 / plan.rate_hz
    t_takeoff = armed_ms + 1000
    t_offboard = t_takeoff + int(round(plan.takeoff_s * 1000.0))
    stream.hold_at(t_takeoff)
    stream.release(armed_ms)
    command_at(stream, t_takeoff, lambda t: vehicle.takeoff(h, timeout_s=t), next_hold_ms=t_offboard)
    vehicle.wait_altitude(h - 0.25, h + 0.25, hold_s=1.0, timeout_s=timeout_s)
    command_at(stream, t_offboard, lambda t: vehicle.change_mode("OFFBOARD", timeout_s=t))
    offboard_ms = t_offboard
    start = trajectory.reference(0.0)
    hover = np.array([0.0, 0.0, h])
    # the whole schedule at once: transfer, settle (stretched to the start grid), path
    move_ms, settle_ms = stream.append(
        transfer_reference(hover, 0.0, start, plan.transfer_s), plan.transfer_s
    )
    settle_ms += int(round(period_ms))
    path_ms = settle_ms + int(round(plan.settle_s * 1000.0))
    grid_ms = int(round(plan.start_grid_s * 1000.0))
    if grid_ms > 0:
        path_ms = int(math.ceil(path_ms / grid_ms) * grid_ms)
    steps = max(0, int(round((path_ms - settle_ms) / period_ms)) - 1)
    stream.append(hold_reference(start.pos_W, start.psi, start.theta), steps * period_ms / 1000.0)
    path_ms, end_ms = stream.append(trajectory.reference, trajectory.duration_s)
    if plan.land:
        stream.hold_at(end_ms)
    wait_stream(vehicle, move_ms, path_ms, description="move to the start and settle", progress_every_s=1e9)
    if vehicle.progress is not None:
        vehicle.progress(
            f"flying {trajectory.name} for {trajectory.duration_s:g} s from vehicle time "
            f"{path_ms / 1000:.2f} s"
        )
    wait_stream(vehicle, path_ms, end_ms, description=f"{trajectory.name} path")
    if plan.land:
        command_at(stream, end_ms, lambda t: vehicle.land(timeout_s=t))
    return FlightTimes(offboard_ms=offboard_ms, path_start_ms=path_ms, path_end_ms=end_ms, late_setpoints=0)
