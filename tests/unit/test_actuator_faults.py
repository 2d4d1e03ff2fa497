"""Actuator failure detection and allocation around a failed actuator (design.md §5.4)."""

import math

import numpy as np
import pytest

from autopilot.control.actuator_faults import ActuatorFaultDetector
from autopilot.control.allocation import AllocationLimits, Allocator
from autopilot.model.airframe import Airframe

AF = Airframe.from_yaml()
DT = 0.01


def _first_order(m, c, tau):
    return [c[i] + (m[i] - c[i]) * math.exp(-DT / tau) for i in range(5)]


def _commands(n, seed=0):
    """A busy command history: every actuator stepping and ramping over its range."""
    rng = np.random.default_rng(seed)
    lo = np.array([0.2 * AF.omega_main_max, -0.5 * AF.omega_tail_max, 0.2 * AF.omega_main_max, -1.0, -1.0])
    hi = np.array([AF.omega_main_max, 0.5 * AF.omega_tail_max, AF.omega_main_max, 1.0, 1.0])
    c = (lo + hi) / 2
    for k in range(n):
        if k % 7 == 0:
            c = rng.uniform(lo, hi)
        yield list(c)


@pytest.mark.parametrize("tau_factor", [0.5, 1.0, 4.0])
def test_a_healthy_actuator_of_any_lag_is_never_flagged(tau_factor):
    det = ActuatorFaultDetector(AF)
    m = [0.5 * AF.omega_main_max, 0.0, 0.5 * AF.omega_main_max, 0.0, 0.0]
    tau = AF.motor_tau * tau_factor
    for c in _commands(5000):
        m = _first_order(m, c, tau)
        m_q = [round(v * 60 / (2 * math.pi)) * 2 * math.pi / 60 for v in m[:3]] + m[3:]  # 1 rpm wire
        assert det.update(c, m_q) == []


def test_a_stuck_rotor_is_found_in_five_steps_of_disagreement_and_a_dead_one_in_five():
    det = ActuatorFaultDetector(AF)
    m = [4000.0, 900.0, 4000.0, 0.1, 0.1]
    found = []
    for k, c in enumerate(_commands(200, seed=3)):
        new = [c[0], c[1], c[2], c[3], c[4]]
        nxt = _first_order(m, new, AF.motor_tau)
        nxt[1] = m[1]                          # the tail stuck
        nxt[0] = m[0] * math.exp(-DT / AF.motor_tau)   # the left main spinning down: off
        m = nxt
        found += [(k, i, t) for i, t in det.update(new, m)]
    kinds = {i: t for _, i, t in found}
    assert kinds == {0: "off", 1: "stuck"}
    assert all(k < 40 for k, _, _ in found)


def test_without_a_fresh_measurement_nothing_is_concluded():
    det = ActuatorFaultDetector(AF)
    for _ in range(50):
        assert det.update([5000.0] * 5, None) == []


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_the_allocation_holds_a_fixed_entry_and_meets_the_moments_with_the_rest(mode):
    """A dead tail held at its measured U entry in every NI_ALLOC_MODE (design.md §5.4), also
    when the unconstrained solution is feasible (modes 1 and 2 solved it without the hold)."""
    al = Allocator(AF, AllocationLimits(mode=mode))
    hover = al.allocate(np.array([0.0, 0.0, 0.0, 0.0, AF.mass * AF.gravity]))
    al.fixed = {4: float(hover.U[4])}
    v = np.array([0.05, 0.0, 0.02, 0.0, AF.mass * AF.gravity])
    res = al.allocate(v)
    assert res.U[4] == hover.U[4]
    assert np.allclose(res.achieved[[0, 2]], v[[0, 2]], atol=1e-6)
    assert al.feasible(res.U)


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_a_dead_main_rotor_is_held_at_its_measured_pair_in_every_mode(mode):
    al = Allocator(AF, AllocationLimits(mode=mode))
    W = AF.mass * AF.gravity
    hover = al.allocate(np.array([0.0, 0.0, 0.0, 0.0, W]))
    held = (0.8 * float(hover.U[0]), 0.8 * float(hover.U[1]))   # spinning down
    al.fixed = {0: held[0], 1: held[1]}
    for v in (np.array([0.0, 0.0, 0.0, 0.0, W]), np.array([0.01, 0.02, 0.0, 0.5, W])):
        res = al.allocate(v)
        assert (float(res.U[0]), float(res.U[1])) == held, (mode, res.U)
        assert al.feasible(res.U)


@pytest.mark.parametrize("rotor, mode", [(0, 0), (2, 0), (0, 2)])
def test_a_stuck_tilt_keeps_its_tilt_and_its_rotor_speed_still_allocated(rotor, mode):
    """The stuck rotor's pair stays on its measured tilt (u_s = tan α u_c) while its Ω moves with
    the demand; the moments and the vertical force are met with the other actuators."""
    al = Allocator(AF, AllocationLimits(mode=mode))
    W = AF.mass * AF.gravity
    alpha = 0.09
    al.fixed_tilt = {rotor: alpha}
    om = []
    for v in (np.array([0.02, 0.01, 0.01, 0.0, W]), np.array([0.02, 0.01, 0.01, 0.0, 1.2 * W])):
        res = al.allocate(v)
        uc, us = float(res.U[rotor]), float(res.U[rotor + 1])
        assert math.atan2(us, uc) == pytest.approx(alpha, abs=1e-9)
        assert (res.alpha1 if rotor == 0 else res.alpha3) == pytest.approx(alpha, abs=1e-9)
        assert al.feasible(res.U)
        assert np.allclose(res.achieved[[0, 1, 2, 4]], v[[0, 1, 2, 4]], rtol=1e-3, atol=1e-3)
        om.append(math.hypot(uc, us))
    assert om[1] > om[0] * 1.05   # its speed answers the larger Z demand


def test_the_pitch_step_sign_of_a_stuck_tilt_is_the_frames_own():
    """X_PITCH_SIGN (design.md §5.4): a small pitch step δθ turns the thrust Z by Z δθ toward
    world x with that sign, the body X it makes up for."""
    from autopilot.control.controller import X_PITCH_SIGN
    from autopilot.model.frames import R_from_euler

    for theta in (-0.3, 0.0, 0.4):
        d = 1e-6
        dx = (R_from_euler(0.0, theta + d, 0.0)[0, 2] - R_from_euler(0.0, theta, 0.0)[0, 2]) / d
        assert math.copysign(1.0, dx) == X_PITCH_SIGN and dx == pytest.approx(math.cos(theta), rel=1e-5)


def test_a_wrong_rotor_a_wrong_tilt_and_a_slow_rotor_are_found_by_their_modelled_response():
    """Design §5.4: the target each really heads for, T = m_prev + Δm / g, against the command:
    a rotor settling at 0.9 of its command is wrong (gain 0.9 fitted), a tilt 0.05 rad off is
    wrong (offset fitted), a rotor ten times slower than the model is slow."""
    det = ActuatorFaultDetector(AF, dt=DT)
    m = [4000.0, 900.0, 4000.0, 0.1, 0.1]
    found = {}
    for k, c in enumerate(_commands(300, seed=4)):
        tgt = [0.9 * c[0], c[1], c[2], c[3] + 0.05, c[4]]
        nxt = _first_order(m, tgt, AF.motor_tau)
        nxt[2] = _first_order(m, c, 10 * AF.motor_tau)[2]
        nxt[3:] = _first_order(m, tgt, AF.servo_tau)[3:]     # the tilts: the servo's time constant
        m = nxt
        for i, t in det.update(c, m):
            found[i] = (k, t)
    assert {i: t for i, (_, t) in found.items()} == {0: "wrong", 2: "slow", 3: "wrong"}
    assert all(k < 60 for k, _ in found.values())
    assert det.correction[0] == pytest.approx(0.9, abs=0.01)
    assert det.correction[3] == pytest.approx(0.05, abs=0.002)
