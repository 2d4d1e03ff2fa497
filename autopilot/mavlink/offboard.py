"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET (design.md §6.2).

mavlink.io "Offboard Control" / PX4 offboard mode conventions:

* SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (x north, y east, z down about home):
  position, velocity, acceleration feed-forward, yaw, yaw rate. ``type_mask``
  (POSITION_TARGET_TYPEMASK) is honoured per axis: bits 0-2 ignore x/y/z, 3-5 vx/vy/vz, 6-8
  ax/ay/az, 10 yaw, 11 yaw rate; a NaN in a used field counts as ignored. Bit 9 (FORCE_SET,
  accelerations are forces) is not supported: with it set the accelerations are ignored.
  Other frames are refused (a STATUSTEXT warning, nothing applied). See
  :class:`autopilot.navigation.setpoints.OffboardTracker` for how partial setpoints are flown.
* The body-pitch setpoint of this tilt-rotor (it can hover pitched, paper §5) comes from
  SET_ATTITUDE_TARGET: the pitch of ``q`` (ZYX Euler of the NED<-FRD quaternion) is the
  pitch setpoint, θ_W = −pitch_FRD (design.md §2); ``body_pitch_rate`` (unless
  BODY_PITCH_RATE_IGNORE) is its rate feed-forward. **Roll, yaw, the roll/yaw rates and the
  thrust are ignored**: roll is made by the lateral loop and heading comes from
  SET_POSITION_TARGET_LOCAL_NED. With ATTITUDE_IGNORE set nothing is applied. The pitch holds
  until the next one and returns to level when OFFBOARD is left.
* Entering OFFBOARD needs a setpoint received within COM_OF_LOSS_T (PX4: stream before switch);
  in OFFBOARD, no setpoint for COM_OF_LOSS_T triggers the COM_OBL_ACT failsafe (vehicle time).
* Scheduling ahead: a setpoint whose ``time_boot_ms`` lies ahead of the vehicle clock (the
  HIL_SENSOR clock, the same one telemetry stamps ``time_boot_ms`` with) is queued and applied
  at that time, so a script flies a path identically at any simulation speed. A sender whose
  first setpoint is more than COM_OF_AHEAD_MAX ahead is taken to stamp with its own unrelated
  clock (MAVSDK uses its host's monotonic clock): its setpoints apply on receipt.
* Hostile input (design.md §6.3): a later setpoint of a synchronised sender stamped more than
  COM_OF_AHEAD_MAX ahead is dropped and counted (:attr:`OffboardService.too_far_ahead`), with
  one STATUSTEXT per sender: no schedule reaches further than that. The stream belongs to one
  source (peer address, sysid, compid: :attr:`OffboardService.owner`) from its first setpoint
  until that source has sent nothing for COM_OF_LOSS_T (scaled as the stream-loss timeout) or
  the vehicle leaves OFFBOARD; another source's setpoints meanwhile are refused (counted, one
  STATUSTEXT per source).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.commander.modes import FlightMode
from autopilot.commander.vehicle import Vehicle
from autopilot.mavlink.heartbeat import statustext
from autopilot.mavlink.schedule_gate import source_of
from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink
from autopilot.model.frames import pitch_from_quat
from autopilot.navigation.setpoints import OffboardSetpoint, PitchSetpoint
from autopilot.params.store import ParamStore

__all__ = ["OffboardService", "position_setpoint_from_msg", "pitch_setpoint_from_msg"]

M = mavlink
US_PER_MS = 1000
FORCE_SET = M.POSITION_TARGET_TYPEMASK_FORCE_SET
YAW_IGNORE = M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
YAW_RATE_IGNORE = M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


_NAN = math.nan
#: Senders whose clock classification is kept (a forgotten one is classified again by its next setpoint).
_SENDERS_MAX = 256


def _masked_w(a: float, b: float, c: float, mask: int, first_bit: int) -> np.ndarray:
    """The NED vector (a, b, c) in W, NaN in each component whose ignore bit is set."""
    # (W = NED · (1, −1, −1): the products in Python floats, the same IEEE operations as the array's)
    return np.array(((_NAN if mask & (1 << first_bit) else a) * 1.0,
                     (_NAN if mask & (2 << first_bit) else b) * -1.0,
                     (_NAN if mask & (4 << first_bit) else c) * -1.0))


def position_setpoint_from_msg(msg, time_us: int) -> OffboardSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) -> W-frame setpoint applying at ``time_us``."""
    m = int(msg.type_mask)
    pos = _masked_w(msg.x, msg.y, msg.z, m, 0)
    vel = _masked_w(msg.vx, msg.vy, msg.vz, m, 3)
    acc = _masked_w(msg.afx, msg.afy, msg.afz, m | (0b111 << 6 if m & FORCE_SET else 0), 6)
    yaw = math.nan if m & YAW_IGNORE else float(msg.yaw)
    yaw_rate = math.nan if m & YAW_RATE_IGNORE else float(msg.yaw_rate)
    return OffboardSetpoint(time_us=time_us, pos_W=pos, vel_W=vel, acc_W=acc, psi=-yaw, psi_dot=-yaw_rate)


def pitch_setpoint_from_msg(msg, time_us: int) -> PitchSetpoint | None:
    """SET_ATTITUDE_TARGET -> pitch setpoint (roll, yaw, thrust ignored), or None if the
    attitude is marked ignored or not finite."""
    m = int(msg.type_mask)
    if m & M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        return None
    q = [float(c) for c in msg.q]
    if not all(map(math.isfinite, q)):
        return None
    qa = np.array(q)
    n = math.sqrt(float(qa.dot(qa)))  # what np.linalg.norm computes for a vector
    if n == 0.0:
        return None
    pitch_frd = pitch_from_quat(*[c / n for c in q])
    rate = math.nan if m & M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE else -float(msg.body_pitch_rate)
    return PitchSetpoint(time_us=time_us, theta=-pitch_frd, theta_dot=rate)


class OffboardService:
    """Feeds offboard setpoints to the Vehicle (module doc).

    Parameters
    ----------
    outbox : for STATUSTEXT warnings.
    vehicle : the Vehicle (``offboard_setpoint``).
    params : COM_OF_AHEAD_MAX.
    sysid, compid : ours.
    """

    def __init__(self, outbox: Outbox, vehicle: Vehicle, params: ParamStore, sysid: int,
                 compid: int = M.MAV_COMP_ID_AUTOPILOT1):
        self.outbox, self.vehicle, self.params = outbox, vehicle, params
        self.sysid, self.compid = sysid, compid
        self._own_clock: dict[tuple, bool] = {}  # sender -> stamps with an unrelated clock
        self._warned_frame = False
        #: the source that owns the stream, whether its latest setpoint came in OFFBOARD, and its receipt [µs]
        self._owner: tuple | None = None
        self._owner_offboard = False
        self._owner_last_us = 0
        #: setpoints dropped: stamped beyond COM_OF_AHEAD_MAX / from a source not owning the stream
        self.too_far_ahead = 0
        self.not_owner = 0
        self._warned: set[tuple] = set()  # (reason, source) told once

    @property
    def owner(self) -> tuple | None:
        """The source (peer, sysid, compid) whose offboard stream the vehicle follows, or None."""
        return self._owner

    def _warn_once(self, reason: str, key: tuple, text: str) -> None:
        if (reason, key) in self._warned or len(self._warned) > 1024:  # bounded: a flood of sources
            return
        self._warned.add((reason, key))
        for m in statustext(text, M.MAV_SEVERITY_WARNING):
            self.outbox.send(m)

    def _take_stream(self, key: tuple, now_us: int) -> bool:
        """May ``key`` feed the stream? Yes if it owns it, or the owner timed out, or the vehicle
        left OFFBOARD since the owner's latest setpoint (then ``key`` takes the stream over)."""
        in_offboard = self.vehicle.mode is FlightMode.OFFBOARD
        if key != self._owner and self._owner is not None and (in_offboard or not self._owner_offboard):
            timeout_us = self.params["COM_OF_LOSS_T"] * self.vehicle.link_time_scale * 1e6
            if now_us - self._owner_last_us <= timeout_us:
                self.not_owner += 1
                self._warn_once("owner", key, f"Offboard: {key[1]}/{key[2]} refused, "
                                f"stream owned by {self._owner[1]}/{self._owner[2]}")
                return False
        self._owner, self._owner_offboard, self._owner_last_us = key, in_offboard, now_us
        return True

    def _time_us(self, msg, key: tuple, now_us: int) -> int | None:
        """The setpoint's application time, or None if it is stamped too far ahead (dropped)."""
        t = int(msg.time_boot_ms) * US_PER_MS
        ahead_max_us = self.params["COM_OF_AHEAD_MAX"] * 1e6
        if key not in self._own_clock:
            if len(self._own_clock) >= _SENDERS_MAX:  # bounded: a crowd of sources (the oldest forgotten)
                del self._own_clock[next(iter(self._own_clock))]
            own = t - now_us > ahead_max_us
            self._own_clock[key] = own
            if own:
                for m in statustext(f"Offboard: sender {key[1]}/{key[2]} clock unsynced, applying on receipt",
                                    M.MAV_SEVERITY_WARNING):
                    self.outbox.send(m)
        if self._own_clock[key]:
            return now_us
        if t - now_us > ahead_max_us:  # design.md §6.3: a schedule is bounded
            self.too_far_ahead += 1
            self._warn_once("ahead", key, f"Offboard: {key[1]}/{key[2]} setpoint too far ahead, dropped")
            return None
        return t

    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        kind = msg.get_type()
        if kind not in ("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET"):
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return False
        key = source_of(msg, peer)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.coordinate_frame != M.MAV_FRAME_LOCAL_NED:
                if not self._warned_frame:
                    self._warned_frame = True
                    for m in statustext(f"Offboard: frame {msg.coordinate_frame} unsupported, use LOCAL_NED",
                                        M.MAV_SEVERITY_WARNING):
                        self.outbox.send(m)
                return True
            t = self._time_us(msg, key, now_us)
            if t is not None and self._take_stream(key, now_us):
                self.vehicle.offboard_setpoint(position_setpoint_from_msg(msg, t), now_us)
            return True
        t = self._time_us(msg, key, now_us)
        if t is None:
            return True
        sp = pitch_setpoint_from_msg(msg, t)
        if sp is not None and self._take_stream(key, now_us):
            self.vehicle.offboard_setpoint(sp, now_us)
        return True

    def tick(self, now_us: int) -> None:
        pass
