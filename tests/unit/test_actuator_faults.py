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


def _servo_law(i):
    """The plant's law of tilt or pitch i (3..7): its time constant, rate limit and pitch range."""
    if i < 5:
        return AF.servo_tau, AF.servo_rate_max, -AF.tilt_max, AF.tilt_max
    b = AF.blade_tail if i == 6 else AF.blade_main
    return AF.pitch_tau, AF.pitch_rate_max, b.pitch_min - b.theta0, b.pitch_max - b.theta0


def _servo_flight(n, slow=(), tau_factor=1.0, noise=0.0, hold=(), seed=5, amp=0.05, every=25):
    """Tilts and pitches (indices 3..7) under small steps and ramps of their commands (the rotors
    steady at their commands): ``slow`` ones at ten times their time constant as the plant's
    ``slow`` makes it (the rewritten target, design.md §3.9), every other at ``tau_factor`` times
    the model's; ``hold`` ones commanded a constant. Yields (k, command, measurement)."""
    from autopilot.control.actuator_model import servo_step

    rng = np.random.default_rng(seed)
    c = [4000.0, 900.0, 4000.0, 0.1, -0.1, 0.0, 0.0, 0.0]
    x = list(c)
    for k in range(n):
        if k % every == 0:
            c = c[:3] + [v if 3 + j in hold else v + rng.uniform(-amp, amp) for j, v in enumerate(c[3:])]
            for i in range(3, 8):   # within 0.8 of each range (beyond it, it is rightly stuck)
                lo, hi = _servo_law(i)[2:]
                c[i] = min(max(c[i], 0.8 * lo), 0.8 * hi)
        for i in range(3, 8):
            tau, rate, lo, hi = _servo_law(i)
            if i in slow:   # the plant's slow: its own step toward the rewritten target
                g, g10 = 1.0 - math.exp(-DT / tau), 1.0 - math.exp(-DT / (10 * tau))
                tgt = x[i] + (c[i] - x[i]) * g10 / g
                x[i] = min(max(servo_step(x[i], tgt, DT, tau, rate), lo), hi)
            else:
                x[i] = min(max(servo_step(x[i], c[i], DT, tau * tau_factor, rate), lo), hi)
        m = x[:3] + [v + noise * rng.standard_normal() for v in x[3:]]
        yield k, list(c), m


@pytest.mark.parametrize("i", [3, 4, 5, 6, 7])
def test_a_slow_tilt_or_pitch_is_found_by_its_response_ratio_with_its_time_constant(i):
    """Design §5.4: ten times its time constant, its error mostly below the model test's 5 thr,
    a tilt or a pitch is found slow by the ratio of its measured to its modelled step within a
    second of commands that move it, and τ̂ is about ten times the model's."""
    det = ActuatorFaultDetector(AF, dt=DT)
    found = {}
    for k, c, m in _servo_flight(300, slow=(i,), amp=0.02):
        for j, t in det.update(c, m):
            found[j] = (k, t)
    assert {j: t for j, (_, t) in found.items()} == {i: "slow"}
    assert found[i][0] < 100
    tau = _servo_law(i)[0]
    assert 5.0 * tau < det.tau_slow[i] < 20.0 * tau


@pytest.mark.parametrize("tau_factor, noise",
                         [(0.5, 0.0), (1.0, 0.0), (4.0, 0.0), (1.0, 0.004), (2.0, 0.002)])
def test_healthy_tilts_and_pitches_of_any_lag_and_noise_are_never_found_slow(tau_factor, noise):
    """A τ four times the model's gives ρ̂ ≈ 0.27, above the bound 0.15; noise raises ρ̂ on
    average (it is in the measured and the modelled step with the same sign): 5000 busy steps
    of tilt and pitch noise up to 0.004 rad, no alarm."""
    det = ActuatorFaultDetector(AF, dt=DT)
    for _, c, m in _servo_flight(5000, tau_factor=tau_factor, noise=noise, amp=0.1, every=7):
        assert det.update(c, m) == []


def test_a_pitch_stuck_at_its_held_command_is_silent_until_the_command_moves():
    """Design §5.4: in NI_ALLOC_MODE 0 the pitch command stays at β0, so a pitch stuck there is
    harmless and must raise no alarm; once its command moves, it is found stuck within steps."""
    det = ActuatorFaultDetector(AF, dt=DT)
    stuck = 0.0
    found = {}
    for k, c, m in _servo_flight(400, hold=(5, 6, 7), amp=0.02):
        if k >= 200:
            c[5] = 0.02 * min(1.0, (k - 200) / 20)    # the command moves (a rotor flown on its pitch)
        m[5] = stuck
        for j, t in det.update(c, m):
            found[j] = (k, t)
    assert list(found) == [5] and found[5][1] == "stuck"
    assert 200 <= found[5][0] < 215


@pytest.mark.parametrize("rotor", [0, 1])
def test_a_stuck_pitchs_rotor_is_never_commanded_beyond_its_speed_range(rotor):
    """Design §5.4: a pitch stuck low needs √(Ω / g_T(δβ)) beyond ω_max for a large demand; the
    rotor is commanded ω_max (±ω2_max for the tail) and the allocation says saturated, so no
    speed it cannot reach is asked (the detector would take the shortfall for a slow rotor)."""
    al = Allocator(AF, AllocationLimits(mode=1))
    W = AF.mass * AF.gravity
    b = AF.blade_tail if rotor == 1 else AF.blade_main
    al.stuck_pitch = {rotor: b.pitch_min - b.theta0}           # stuck at its lowest pitch
    v = np.array([0.0, 1.0 if rotor == 1 else 0.0, 0.0, 0.0, 1.5 * W])
    res = al.allocate(v)
    w = (res.omega1, res.omega2, res.omega3)[rotor]
    w_max = AF.omega_tail_max if rotor == 1 else AF.omega_main_max
    assert abs(w) <= w_max and abs(res.cmd[rotor]) <= 1.0 and res.saturated


@pytest.mark.parametrize("tau_factor, led", [(10.0, True), (80.0, False), (math.inf, False)])
def test_a_slow_tilt_is_led_by_g_over_its_own_gain_unless_too_slow_to_lead(tau_factor, led):
    """Design §5.4: k = g / ĝ (9.0 at ten times τ_s), the command α_meas + k (α_wanted − α_meas)
    clipped to the range; a tilt that would need k > LEAD_MAX (or whose τ̂ is not finite) is not
    led (held as a stuck one, with the actuator failsafe)."""
    from autopilot.core import LEAD_MAX, FlightCore
    from autopilot.model.datatypes import ActuatorState
    from autopilot.params.store import ParamStore

    core = FlightCore(AF, ParamStore.load(persist=False), np.array([0.21, 0.0, -0.43]), DT)
    core.actuator_faults.tau_slow[3] = tau_factor * AF.servo_tau
    assert core._lead_slow_tilt(3) == led
    if not led:
        assert core._lead == {} and core.controller.slow_tilts == set()
        return
    g = 1.0 - math.exp(-DT / AF.servo_tau)
    k = g / (1.0 - math.exp(-DT / (10.0 * AF.servo_tau)))
    assert core._lead[3] == pytest.approx(k) and 8.5 < k < 9.5 < LEAD_MAX
    assert core.controller.slow_tilts == {3} and core.controller.actuators.servo_tau == AF.servo_tau
    m = ActuatorState(4000.0, 900.0, 4000.0, 0.1, 0.2)
    a1, a3 = core._led(0.12 / AF.tilt_max, 0.3 / AF.tilt_max, m)
    assert a1 * AF.tilt_max == pytest.approx(0.1 + k * 0.02) and a3 == 0.3 / AF.tilt_max   # only tilt 1
    assert core._led(1.0, 0.0, m)[0] == 1.0                                             # clipped
