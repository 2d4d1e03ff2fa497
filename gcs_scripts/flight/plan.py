"""Flying a reference case over MAVLink offboard: the code every manoeuvre script shares.

:func:`fly_reference` streams time-tagged offboard setpoints for a reference (a function of
time giving :class:`autopilot.model.datatypes.Reference` in the paper frames) **ahead of the
vehicle clock**: each setpoint carries the ``time_boot_ms`` at which it applies, and the
stream stays ``lead_s`` of vehicle time ahead of the latest ``time_boot_ms`` heard. The
autopilot queues and applies each one at its time (design.md §6.2), so the flight is the same
at any simulation speed as long as the script keeps ahead.

:func:`fly_case` is the whole flight card: wait for the vehicle, arm (retrying while the
pre-arm checks still fail), take off to the hover height, enter OFFBOARD holding position,
move to the case's start point by a minimum-jerk transfer and settle, fly the case, land and
wait for the auto-disarm. The path clock (path time 0) is the returned ``path_start_ms``.

The setpoints and their conversion to MAVLink (design.md §2) are :mod:`gcs_scripts.flight.setpoints`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.navigation.trajectory import Trajectory
from gcs_scripts.client.vehicle import CommandFailed, Vehicle, WaitTimeout
from gcs_scripts.flight.setpoints import (
    ReferenceFn,
    SetpointStream,
    hold_reference,
    transfer_reference,
)

__all__ = [
    "FlightAborted",
    "wait_stream",
    "FlightPlan",
    "FlightTimes",
    "fly_reference",
    "fly_case",
    "arm_when_ready",
    "follow_to_ground",
]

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


class FlightAborted(RuntimeError):
    """The vehicle left the flight the script was flying (disarmed, or a failsafe changed the mode).

    Raised by :func:`fly_case` with ``path_start_ms`` (the path's planned start, None if it was
    not yet scheduled) and ``abort_ms`` (the vehicle time it was seen) [ms, vehicle time]."""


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


def follow_to_ground(vehicle: Vehicle, limit_s: float = 60.0, after_s: float = 2.0) -> bool:
    """After the vehicle left the flight (a failsafe: it lands, or disarms and falls): watch it
    until it is on the ground (EXTENDED_SYS_STATE MAV_LANDED_STATE_ON_GROUND while armed, or
    disarmed), then ``after_s`` more of vehicle time (a fall reaches the ground, the plant's truth
    log records the contact), at most ``limit_s`` of vehicle time in all (design.md §7.1). True if
    it was seen on the ground. Never raises on a stalled link: it just stops watching."""
    t_end = vehicle.clock.now() + limit_s
    down = False
    try:
        while vehicle.clock.now() < t_end and not down:
            vehicle.wait_vehicle_time(0.5, reason="the vehicle to reach the ground after the failsafe")
            down = (not vehicle.armed) or vehicle.landed_state() == "MAV_LANDED_STATE_ON_GROUND"
        if down:
            vehicle.wait_vehicle_time(after_s, reason="the contact to be logged")
    except (WaitTimeout, OSError):
        return down
    return down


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
        planned: dict = {}
        try:
            times = _fly_armed(vehicle, stream, trajectory, plan, t_ms, timeout_s, planned)
        except FlightAborted as exc:  # where the path lies, for the caller's outcome (design.md §7.1)
            exc.path_start_ms = planned.get("path_start_ms")
            exc.abort_ms = vehicle.time_boot_ms
            raise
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
    planned: dict | None = None,
) -> FlightTimes:
    """fly_case from the take-off to the landing command, every command at a planned time;
    ``planned`` gets the path's ``path_start_ms`` as soon as it is scheduled."""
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
    if planned is not None:
        planned["path_start_ms"] = path_ms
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
