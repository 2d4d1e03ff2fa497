"""Offboard setpoints as MAVLink carries them, and the stream that sends them ahead of the vehicle clock.

:func:`setpoint_ned` converts a :class:`autopilot.model.datatypes.Reference` (paper frames) to the NED
setpoint SET_POSITION_TARGET_LOCAL_NED carries; the conversion to MAVLink happens here and only
here (design.md §2): NED position, velocity and acceleration, yaw about down (ψ_NED = −ψ), MAVLink
pitch (θ_FRD = −θ). :func:`hold_reference` and :func:`transfer_reference` are the references of
the flight card's hold and minimum-jerk transfer; :class:`SetpointStream` sends a schedule of
them time-tagged, ``lead_s`` of vehicle time ahead (used by :mod:`gcs_scripts.flight.plan`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.model import frames
from autopilot.model.datatypes import Reference
from autopilot.navigation.trajectory import min_jerk
from gcs_scripts.client.vehicle import Vehicle

__all__ = ["NedSetpoint", "SetpointStream", "setpoint_ned", "transfer_reference", "hold_reference",
           "ReferenceFn"]

ReferenceFn = Callable[[float], Reference]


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
    """The MAVLink setpoint of a paper-frame reference (design.md §2: ψ_NED = −ψ, θ_FRD = −θ).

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
