"""The in-process flight after a failsafe: what the commander would fly, down to the ground
(design.md §7.1).

Over UDP the commander takes over at a failsafe and lands or terminates; in process there is
no commander, so the loop flies its action here until the vehicle reaches the ground, and the
flight JSON gets its ``touchdown``: ``{t_s, vz_mps, position, tilt_deg}`` (path time of the
first foot contact, or, on its back, of the CoM within gear_height of the ground; the true
vertical speed of the last sample before it (within one step the stiff contact has already
slowed the vehicle); the true position at the contact; the true tilt of body z from the
vertical there, design.md §7.1).
``land`` descends as AUTO.LAND does
(a :class:`autopilot.navigation.setpoints.MotionProfile` from the estimate, at MPC_LAND_SPEED,
over the estimated position, to the ground) until the commander's land detector
(:class:`autopilot.commander.land_detector.LandDetector`, on the estimate) says landed, then
stops the rotors as the commander does (no reference: rotors off), so the vehicle settles the
last centimetres onto its feet instead of hovering on a profile that only nears z = 0;
``terminate`` and ``disarm`` stop the rotors and the vehicle falls. Other actions (hold, RTL,
none) fly on elsewhere: no touchdown. The path's records are not extended (the score stays the
path's); a vehicle that tips over on the way is followed to the ground all the same (its
``tilt_deg`` then above 90°: the attitude at impact is part of what an action is judged by,
design.md §5.4); one that does not reach the ground within
``limit_s`` has no touchdown and says so.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.commander.land_detector import LandDetector
from autopilot.model.datatypes import ActuatorCommand, Reference
from autopilot.navigation.setpoints import MotionLimits, MotionProfile

__all__ = ["fly_failsafe_to_ground", "LANDING_ACTIONS"]

LANDING_ACTIONS = ("land", "terminate", "disarm")


def foot_reach(q, gear: float, gx: float, gy: float) -> float:
    """How far below the CoM the vehicle reaches [m]: its lowest foot (±gear_x, ±gear_y,
    −gear_height in B), and never less than gear_height (a vehicle on its back lands on its
    rotors, not its feet): a level vehicle's is gear_height."""
    w, x, y, z = (float(v) for v in q)
    r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    low = max(-(sx * gx * r20 + sy * gy * r21 - gear * r22) for sx in (-1, 1) for sy in (-1, 1))
    return max(gear, low)


def fly_failsafe_to_ground(plant, core, frame, action: str, params, t_offset_us: int, psi: float,
                           limit_s: float = 60.0) -> dict:
    """Fly ``action`` from ``frame`` (the step the failsafe acted at) until the first foot
    contact. Returns ``{"touchdown": {...} | None, "why": str}`` (why: the reason there is none)."""
    if action not in LANDING_ACTIONS:
        return {"touchdown": None, "why": f"{action}: no landing"}
    gear = float(plant.ground.gear_height)
    gx, gy = float(plant.ground.gear_x), float(plant.ground.gear_y)
    nav = core.last.nav if core.last is not None else None
    pos0 = np.asarray(nav.pos_W if nav is not None else frame.truth.pos_W, dtype=float)
    vel0 = np.asarray(nav.vel_W if nav is not None else frame.truth.vel_W, dtype=float)
    prof = MotionProfile(pos0, vel0)
    target = np.array([pos0[0], pos0[1], 0.0])
    lim = MotionLimits.from_params(params, v_down=float(params["MPC_LAND_SPEED"]))
    dt = plant.dt_s
    vz_before = float(frame.truth.vel_W[2])  # the last sample in the air: the contact spring is stiff
    detector = LandDetector(params)
    detector.landed = False      # in the air at the failsafe
    down = False
    for _ in range(int(limit_s / dt)):
        tr = frame.truth
        z = float(tr.pos_W[2])
        R22 = 1.0 - 2.0 * (tr.q_WB[1] ** 2 + tr.q_WB[2] ** 2)   # body z . world z
        if not math.isfinite(z):
            return {"touchdown": None, "why": "non-finite state before the ground"}
        if z <= foot_reach(tr.q_WB, gear, gx, gy):
            return {"touchdown": {"t_s": (frame.time_us - t_offset_us) * 1e-6,
                                  "vz_mps": vz_before,
                                  "position": [float(v) for v in tr.pos_W],
                                  "tilt_deg": math.degrees(math.acos(max(-1.0, min(1.0, R22))))}, "why": ""}
        vz_before = float(tr.vel_W[2])
        if action == "land" and not down:
            prof.step(target, dt, lim)
            ref = Reference(pos_W=prof.pos, vel_W=prof.vel, acc_W=prof.acc, psi=psi)
            out = core.step(frame, ref, armed=True)
            cmd = out.cmd
            down = detector.update(frame.time_us, out.nav)
        elif action == "land":  # landed: the commander's navigator gives no reference, rotors off
            cmd = core.step(frame, None, armed=True).cmd
        else:
            cmd = ActuatorCommand(frame.time_us, 0.0, 0.0, 0.0, 0.0, 0.0, False)
        frame = plant.step(cmd)
    return {"touchdown": None, "why": f"not on the ground within {limit_s:g} s"}
