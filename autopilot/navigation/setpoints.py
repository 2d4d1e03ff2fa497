"""Reference generation for the vehicle modes and the offboard setpoint queue (design.md §4, §6.2).

Everything here is in the paper's W frame (x north, y west, z up), SI units, vehicle time in
integer microseconds; the MAVLink boundary (:mod:`autopilot.mavlink.offboard`) converts from
NED. Pure classes: values in, values out.

:class:`MotionProfile` makes the smooth references of hold, takeoff, land, RTL, reposition and
mission legs: a jerk-limited, acceleration-limited, speed-limited chase of a target point. The
state (p, v, a) is integrated exactly at each step (``p += v dt + a dt²/2``, ``v += a dt``), so
the velocity and acceleration feed-forward are the derivatives of the position reference. The
commanded velocity is PX4's "sqrt-linear" braking curve: ``k d`` near the target and
``sqrt(2 a_b (d - a_b / 2k²))`` further out, capped at the speed limit, with the braking
acceleration ``a_b`` half the limit so the jerk-limited acceleration can follow it without
overshoot. Horizontal and vertical motion have separate limits (climb and descent differ).

:class:`OffboardQueue` holds offboard setpoints in time order; one whose time lies ahead of
the vehicle clock waits until then (so a script can fly a path identically at any sim speed).
:class:`OffboardTracker` turns the applied setpoints into a Reference, honouring per axis which
fields were given (PX4 offboard semantics): a given position is tracked as sent, with the given
velocity and acceleration as feed-forward (zero if not given); a velocity-only axis integrates
its position reference; an axis with neither holds its last reference.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from autopilot.model.datatypes import Reference
from autopilot.model.frames import wrap_pi_neg
from autopilot.params.store import ParamStore

__all__ = [
    "MotionLimits",
    "MotionProfile",
    "AngleProfile",
    "OffboardSetpoint",
    "PitchSetpoint",
    "OffboardQueue",
    "OffboardTracker",
    "ReferenceShaper",
    "OffboardInput",
]


@dataclass(slots=True)
class MotionLimits:
    """Speed [m/s], acceleration [m/s²] and jerk [m/s³] limits of a generated reference."""

    v_xy: float
    v_up: float
    v_down: float
    a_xy: float
    a_z: float
    jerk: float

    @classmethod
    def from_params(cls, p: ParamStore, v_xy: float | None = None, v_up: float | None = None,
                    v_down: float | None = None) -> MotionLimits:
        """The MPC_* limits, with optional speed overrides (takeoff, land, mission speed)."""
        return cls(v_xy=p["MPC_XY_CRUISE"] if v_xy is None else v_xy,
                   v_up=p["MPC_Z_VEL_MAX_UP"] if v_up is None else v_up,
                   v_down=p["MPC_Z_VEL_MAX_DN"] if v_down is None else v_down,
                   a_xy=p["MPC_ACC_HOR"], a_z=p["MPC_ACC_VERT"], jerk=p["MPC_JERK_MAX"])


def _gains(a_max: float, jerk: float) -> tuple[float, float, float, float]:
    """(k_v, k, a_b, d_lin) of the chase: velocity gain k_v = jerk / a_max (the jerk-limited
    acceleration then settles within one velocity-loop time constant), position gain k = k_v / 4
    (critically damped), braking acceleration a_b = a_max / 2, and the distance a_b / k² where
    the linear and square-root braking curves meet."""
    k_v = jerk / a_max
    k = 0.25 * k_v
    a_b = 0.5 * a_max
    return k_v, k, a_b, a_b / (k * k)


def _speed(d: float, k: float, a_b: float, d_lin: float, v_max: float) -> float:
    """PX4 sqrt-linear braking speed at distance ``d`` from the target, capped at ``v_max``."""
    return min(k * d if d <= d_lin else math.sqrt(2.0 * a_b * (d - 0.5 * d_lin)), v_max)


def _chase1(e: float, v: float, a: float, v_max: float, a_max: float, jerk: float, dt: float) -> float:
    """Next acceleration of a jerk/acc/speed-limited 1-D chase of the error ``e`` (plain floats:
    this runs every step, where small numpy arrays cost more than the maths)."""
    k_v, k, a_b, d_lin = _gains(a_max, jerk)
    v_des = math.copysign(_speed(abs(e), k, a_b, d_lin, v_max), e)
    a_des = max(-a_max, min(a_max, k_v * (v_des - v)))
    step = jerk * dt
    return a + max(-step, min(step, a_des - a))


def _chase2(ex: float, ey: float, v: tuple[float, float], a: tuple[float, float], v_max: float,
            a_max: float, jerk: float, dt: float) -> tuple[float, float]:
    """The 2-D (horizontal) chase: as :func:`_chase1`, with the limits on vector norms."""
    k_v, k, a_b, d_lin = _gains(a_max, jerk)
    d = math.hypot(ex, ey)
    scale = _speed(d, k, a_b, d_lin, v_max) / d if d > 0.0 else 0.0
    ax, ay = k_v * (ex * scale - v[0]), k_v * (ey * scale - v[1])
    n = math.hypot(ax, ay)
    if n > a_max:
        ax, ay = ax * a_max / n, ay * a_max / n
    dx, dy = ax - a[0], ay - a[1]
    n = math.hypot(dx, dy)
    step = jerk * dt
    if n > step:
        dx, dy = dx * step / n, dy * step / n
    return a[0] + dx, a[1] + dy


class MotionProfile:
    """Smooth 3-D reference that chases a target point under :class:`MotionLimits`.
    ``pos``, ``vel``, ``acc`` are (3,) arrays (W frame)."""

    def __init__(self, pos_W, vel_W=None, acc_W=None):
        self._p = [float(x) for x in pos_W]
        self._v = [0.0, 0.0, 0.0] if vel_W is None else [float(x) for x in vel_W]
        self._a = [0.0, 0.0, 0.0] if acc_W is None else [float(x) for x in acc_W]

    @property
    def pos(self) -> np.ndarray:
        return np.array(self._p)

    @property
    def vel(self) -> np.ndarray:
        return np.array(self._v)

    @property
    def acc(self) -> np.ndarray:
        return np.array(self._a)

    def step(self, target_W, dt: float, lim: MotionLimits) -> None:
        """Advance by ``dt`` [s] toward ``target_W``."""
        tx, ty, tz = (float(x) for x in target_W)
        p, v, a = self._p, self._v, self._a
        axy = _chase2(tx - p[0], ty - p[1], (v[0], v[1]), (a[0], a[1]), lim.v_xy, lim.a_xy, lim.jerk, dt)
        ez = tz - p[2]
        az = _chase1(ez, v[2], a[2], lim.v_up if ez >= 0.0 else lim.v_down, lim.a_z, lim.jerk, dt)
        acc = (axy[0], axy[1], az)
        half_dt2 = 0.5 * dt * dt
        self._p = [pi + vi * dt + ai * half_dt2 for pi, vi, ai in zip(p, v, acc)]
        self._v = [vi + ai * dt for vi, ai in zip(v, acc)]
        self._a = list(acc)

    def distance(self, target_W) -> float:
        return math.dist(self._p, [float(x) for x in target_W])


class AngleProfile:
    """Smooth 1-D angle reference [rad] (heading or pitch) chasing a target, wrapped at ±pi
    when ``wrap`` is set. Limits: rate [rad/s], acceleration [rad/s²], jerk [rad/s³]."""

    def __init__(self, angle: float, rate: float = 0.0, acc: float = 0.0, wrap: bool = True):
        self.angle, self.rate, self.acc, self.wrap = float(angle), float(rate), float(acc), wrap

    def step(self, target: float, dt: float, rate_max: float, acc_max: float, jerk: float) -> None:
        e = wrap_pi_neg(target - self.angle) if self.wrap else target - self.angle
        a = _chase1(e, self.rate, self.acc, rate_max, acc_max, jerk, dt)
        self.angle = self.angle + self.rate * dt + 0.5 * a * dt * dt
        if self.wrap:
            self.angle = wrap_pi_neg(self.angle)
        self.rate += a * dt
        self.acc = a


@dataclass(slots=True)
class OffboardSetpoint:
    """One SET_POSITION_TARGET_LOCAL_NED, converted to W. NaN marks a field not given
    (type_mask ignore bit set). ``time_us`` is when it applies (vehicle time)."""

    time_us: int
    pos_W: np.ndarray
    vel_W: np.ndarray
    acc_W: np.ndarray
    psi: float = math.nan
    psi_dot: float = math.nan


@dataclass(slots=True)
class PitchSetpoint:
    """Body-pitch setpoint (SET_ATTITUDE_TARGET's pitch; paper θ = −pitch_FRD) [rad], and its
    rate [rad/s] (NaN: not given)."""

    time_us: int
    theta: float
    theta_dot: float = math.nan


class OffboardQueue:
    """Setpoints waiting for their time, in (time, arrival) order; bounded length."""

    def __init__(self, max_len: int):
        self.max_len = int(max_len)
        self._heap: list[tuple[int, int, OffboardSetpoint | PitchSetpoint]] = []
        self._seq = 0

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, sp: OffboardSetpoint | PitchSetpoint) -> bool:
        """Queue ``sp``; False (refused) when full."""
        if len(self._heap) >= self.max_len:
            return False
        heapq.heappush(self._heap, (sp.time_us, self._seq, sp))
        self._seq += 1
        return True

    def pop_due(self, now_us: int) -> list[OffboardSetpoint | PitchSetpoint]:
        """Every queued setpoint with time_us <= now_us, oldest first."""
        out = []
        while self._heap and self._heap[0][0] <= now_us:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def clear(self) -> None:
        self._heap.clear()


def _floats3(v) -> list[float]:
    """A 3-vector as a list of Python floats (``tolist`` for a float64 array: the same values)."""
    return v.tolist() if type(v) is np.ndarray and v.dtype == np.float64 else [float(x) for x in v]


class OffboardTracker:
    """The offboard Reference: the latest applied setpoint, per-axis semantics (module doc).

    Per-axis state is kept as Python floats (three-element lists): this runs every vehicle
    step, and numpy's per-call overhead on 3-vectors was most of its cost; the arithmetic is
    the same IEEE double arithmetic, so the reference is bit-identical."""

    def __init__(self, ref: Reference):
        self._pos = [float(v) for v in ref.pos_W]
        self._vel_sp = [math.nan] * 3
        self._acc_sp = [math.nan] * 3
        self._pos_given = [False] * 3
        self._psi = float(ref.psi)
        self._psi_dot_sp = math.nan
        self._yaw_given = False
        self._theta = float(ref.theta)
        self._theta_dot = 0.0
        self._t_last_us: int | None = None

    def apply(self, sp: OffboardSetpoint | PitchSetpoint) -> None:
        if isinstance(sp, PitchSetpoint):
            self._theta = float(sp.theta)
            self._theta_dot = 0.0 if math.isnan(sp.theta_dot) else float(sp.theta_dot)
            return
        x, y, z = _floats3(sp.pos_W)
        given = [x == x, y == y, z == z]  # not NaN
        old = self._pos
        self._pos = [x if given[0] else old[0], y if given[1] else old[1], z if given[2] else old[2]]
        self._pos_given = given
        self._vel_sp = _floats3(sp.vel_W)
        self._acc_sp = _floats3(sp.acc_W)
        self._yaw_given = not math.isnan(sp.psi)
        if self._yaw_given:
            self._psi = wrap_pi_neg(float(sp.psi))
        self._psi_dot_sp = float(sp.psi_dot)

    def reference(self, now_us: int) -> Reference:
        """The reference at ``now_us``; velocity-only axes and yaw-rate-only heading integrate."""
        dt = 0.0 if self._t_last_us is None else max(0, now_us - self._t_last_us) * 1e-6
        self._t_last_us = now_us
        vsp = self._vel_sp
        vel = [0.0 if v != v else v for v in vsp]  # v != v: NaN, not given
        pos = self._pos
        given = self._pos_given
        for i in range(3):
            if not given[i] and vsp[i] == vsp[i]:
                pos[i] = pos[i] + vel[i] * dt
        psi_dot = 0.0 if math.isnan(self._psi_dot_sp) else self._psi_dot_sp
        if not self._yaw_given:
            self._psi = wrap_pi_neg(self._psi + psi_dot * dt)
        acc = [0.0 if v != v else v for v in self._acc_sp]
        return Reference(pos_W=np.array(pos), vel_W=np.array(vel), acc_W=np.array(acc),
                         theta=self._theta, theta_dot=self._theta_dot, psi=self._psi, psi_dot=psi_dot)


class ReferenceShaper:
    """The smooth Reference of the non-offboard modes: a :class:`MotionProfile` for the position
    and :class:`AngleProfile` s for the heading (toward a target) and the body pitch (toward
    level). Seeded from the previous reference when there is one (continuity across mode
    changes, e.g. leaving OFFBOARD), else from the estimate at rest."""

    def __init__(self, params: ParamStore):
        self.params = params
        self.profile: MotionProfile | None = None
        self._yaw: AngleProfile | None = None
        self._theta: AngleProfile | None = None

    def reset(self) -> None:
        self.profile = self._yaw = self._theta = None

    def seed(self, last: Reference | None, pos_W, psi: float) -> None:
        """Start from ``last`` (or at rest at ``pos_W`` facing ``psi``) unless already running."""
        if self.profile is not None:
            return
        if last is not None:
            self.profile = MotionProfile(last.pos_W, last.vel_W, last.acc_W)
            self._yaw = AngleProfile(last.psi, last.psi_dot, last.psi_ddot)
            self._theta = AngleProfile(last.theta, last.theta_dot, last.theta_ddot, wrap=False)
        else:
            self.profile = MotionProfile(pos_W)
            self._yaw = AngleProfile(psi)
            self._theta = AngleProfile(0.0, wrap=False)

    def step(self, target_W, psi_target: float, dt: float, lim: MotionLimits) -> Reference:
        """Advance toward ``target_W`` / ``psi_target`` with the pitch returning to level."""
        p = self.params
        jerk_ratio = p["MPC_JERK_MAX"] / p["MPC_ACC_HOR"]  # angle jerk = angle acc * (jerk / acc)
        self.profile.step(target_W, dt, lim)
        yaw_acc, pit_acc = p["MPC_YAWACC_MAX"], p["MPC_PITACC_MAX"]
        self._yaw.step(psi_target, dt, p["MPC_YAWR_MAX"], yaw_acc, yaw_acc * jerk_ratio)
        self._theta.step(0.0, dt, p["MPC_PITR_MAX"], pit_acc, pit_acc * jerk_ratio)
        pr, y, th = self.profile, self._yaw, self._theta
        return Reference(pos_W=pr.pos, vel_W=pr.vel, acc_W=pr.acc,
                         theta=th.angle, theta_dot=th.rate, theta_ddot=th.acc,
                         psi=y.angle, psi_dot=y.rate, psi_ddot=y.acc)

    def distance(self, target_W) -> float:
        return self.profile.distance(target_W)


#: A pitch schedule lagging the position schedule by more than this has stopped (the sender
#: went on with positions only) and no longer holds the clock [µs].
PITCH_SCHEDULE_LAG_US = 500_000


class OffboardInput:
    """Everything offboard on the vehicle side: the schedule queue, the latest applied position
    and pitch setpoints, the stream's last activity (receipt or application, vehicle time) and,
    while OFFBOARD is active, the tracker that turns them into the Reference."""

    def __init__(self, queue_len: int):
        self.queue = OffboardQueue(queue_len)
        self.last_us: int | None = None
        self._pos_sp: OffboardSetpoint | None = None
        self._pitch_sp: PitchSetpoint | None = None
        self.tracker: OffboardTracker | None = None
        #: the latest times a *scheduled* (ahead-of-the-clock) position / pitch setpoint was queued for
        self.pos_until_us: int | None = None
        self.pitch_until_us: int | None = None

    @property
    def scheduled_until_us(self) -> int | None:
        """How far the scheduled stream covers the clock: the position schedule, or, while a
        pitch schedule runs alongside it (within PITCH_SCHEDULE_LAG_US), the earlier of the two,
        so a step never runs with its position setpoint in and its pitch not yet read, whatever
        order the sender uses. A pitch schedule that fell further behind has stopped."""
        pos, pitch = self.pos_until_us, self.pitch_until_us
        if pos is None or pitch is None or pitch >= pos or pos - pitch > PITCH_SCHEDULE_LAG_US:
            return pos
        return pitch

    @scheduled_until_us.setter
    def scheduled_until_us(self, value: int | None) -> None:
        """Set (None: end) both schedules, e.g. a disarm ends a scheduled flight."""
        self.pos_until_us = self.pitch_until_us = value

    def receive(self, sp: OffboardSetpoint | PitchSetpoint, now_us: int) -> bool:
        """A setpoint arrived: apply it now or queue it for ``sp.time_us``; False if dropped."""
        self.last_us = now_us if self.last_us is None else max(self.last_us, now_us)
        if sp.time_us <= now_us:
            self._apply(sp)
            return True
        if not self.queue.push(sp):
            return False
        if isinstance(sp, OffboardSetpoint):
            if self.pos_until_us is None or sp.time_us > self.pos_until_us:
                self.pos_until_us = sp.time_us
        elif self.pitch_until_us is None or sp.time_us > self.pitch_until_us:
            self.pitch_until_us = sp.time_us
        return True

    def advance(self, now_us: int) -> None:
        """Apply every queued setpoint that has become due."""
        for sp in self.queue.pop_due(now_us):
            self._apply(sp)

    def _apply(self, sp: OffboardSetpoint | PitchSetpoint) -> None:
        if isinstance(sp, PitchSetpoint):
            self._pitch_sp = sp
        else:
            self._pos_sp = sp
        if self.last_us is None or sp.time_us > self.last_us:
            self.last_us = sp.time_us
        if self.tracker is not None:
            self.tracker.apply(sp)

    def stream_ok(self, now_us: int | None, timeout_s: float) -> bool:
        return self.last_us is not None and now_us is not None and now_us - self.last_us <= timeout_s * 1e6

    def start(self, ref: Reference) -> None:
        """(Re)start tracking from ``ref`` with the latest setpoints."""
        self.tracker = OffboardTracker(ref)
        for sp in (self._pos_sp, self._pitch_sp):
            if sp is not None:
                self.tracker.apply(sp)

    def stop(self) -> None:
        self.tracker = None

    def clear(self) -> None:
        self.queue.clear()
        self.last_us = None
        self.tracker = None
        self.pos_until_us = self.pitch_until_us = None
