"""Actuators: first-order motors, rate-limited servos, limits, arming and NaN handling
(design.md §3.1-3.2)."""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorCommand
from autopilot.model.sim_config import load_sim_config
from sitl.actuators import ActuatorParams, actuator_step, array_to_state, command_targets, state_to_array
from sitl.dynamics import N_STATE, Dynamics
from sitl.ground import GroundParams

AF = Airframe.from_yaml()
P = ActuatorParams.from_airframe(AF)
H = 1e-3
NO_GROUND = dataclasses.replace(GroundParams.from_section(load_sim_config()["ground"]), enabled=False)


def cmd(w1=0.0, tail=0.0, w3=0.0, a1=0.0, a3=0.0, armed=True):
    return ActuatorCommand(time_us=0, w1=w1, tail=tail, w3=w3, a1=a1, a3=a3, armed=armed)


def run(act, target, n):
    out = [np.array(act, float)]
    for _ in range(n):
        out.append(actuator_step(out[-1], target, P, H))
    return np.array(out)


def test_command_map_follows_the_hil_actuator_controls_channels():
    t = command_targets(cmd(0.5, -0.25, 0.75, 0.5, -1.0), P, np.zeros(8))
    assert np.allclose(t, [0.5 * P.omega_main_max, -0.25 * P.omega_tail_max, 0.75 * P.omega_main_max,
                           0.5 * P.tilt_max, -P.tilt_max, 0.0, 0.0, 0.0])


def test_commands_are_clipped_to_the_actuator_limits():
    t = command_targets(cmd(1.7, -3.0, -0.2, 2.0, -2.0), P, np.zeros(8))
    assert np.allclose(t, [P.omega_main_max, -P.omega_tail_max, 0.0, P.tilt_max, -P.tilt_max, 0.0, 0.0, 0.0])


def test_non_finite_rotor_commands_count_as_zero_and_tilts_hold():
    now = np.array([3000.0, 9000.0, 3000.0, 0.2, -0.3, 0.0, 0.0, 0.0])
    t = command_targets(cmd(math.nan, math.inf, -math.inf, math.nan, math.inf), P, now)
    assert np.array_equal(t, [0.0, 0.0, 0.0, 0.2, -0.3, 0.0, 0.0, 0.0])


def test_disarmed_targets_stop_the_rotors_and_keep_the_tilt_commands():
    t = command_targets(cmd(1.0, 1.0, 1.0, 0.5, 0.5, armed=False), P, np.zeros(8))
    assert np.array_equal(t[:3], [0.0, 0.0, 0.0]) and np.allclose(t[3:5], 0.5 * P.tilt_max)


def test_motor_reaches_63_percent_after_one_time_constant():
    n = round(P.motor_tau / H)
    tr = run(np.zeros(8), np.array([5000.0, -20000.0, 5000.0, 0.0, 0.0, 0.0, 0.0, 0.0]), n)
    assert tr[-1, 0] == pytest.approx(5000.0 * (1 - math.exp(-1)), rel=1e-12)
    assert tr[-1, 1] == pytest.approx(-20000.0 * (1 - math.exp(-1)), rel=1e-12)


def test_armed_false_spins_the_rotors_down_with_the_motor_time_constant():
    now = np.array([5000.0, -20000.0, 5000.0, 0.1, 0.1, 0.0, 0.0, 0.0])
    target = command_targets(cmd(1.0, 1.0, 1.0, 0.1 / P.tilt_max, 0.1 / P.tilt_max, armed=False), P, now)
    tr = run(now, target, round(3 * P.motor_tau / H))
    assert np.allclose(tr[-1, :3], now[:3] * math.exp(-3), rtol=1e-12)
    assert np.all(np.diff(np.abs(tr[:, 0])) < 0)


def test_servo_slews_at_its_rate_limit_on_a_large_step():
    tr = run(np.zeros(8), np.array([0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0]), 100)
    rate = np.diff(tr[:, 3]) / H
    assert np.max(np.abs(rate)) <= P.servo_rate_max * (1 + 1e-12)
    assert rate[0] == pytest.approx(P.servo_rate_max) and tr[-1, 4] == pytest.approx(-0.5)


def test_servo_is_first_order_below_its_rate_limit():
    step = 0.5 * P.servo_rate_max * P.servo_tau  # initial rate half the limit
    n = round(P.servo_tau / H)
    tr = run(np.zeros(8), np.array([0.0, 0.0, 0.0, step, 0.0, 0.0, 0.0, 0.0]), n)
    assert tr[-1, 3] == pytest.approx(step * (1 - math.exp(-1)), rel=1e-12)


def test_tilt_never_exceeds_tilt_max():
    tr = run(np.array([0, 0, 0, P.tilt_max, -P.tilt_max, 0.0, 0.0, 0.0]),
             np.array([0, 0, 0, 10.0, -10.0, 0.0, 0.0, 0.0]), 50)
    assert np.max(np.abs(tr[:, 3:5])) <= P.tilt_max


def test_kernel_actuator_trajectory_equals_the_reference_step():
    dyn = Dynamics(AF, NO_GROUND, 1.0 / H, "numba")
    x = np.zeros(N_STATE)
    x[6], x[2] = 1.0, 5.0
    a = np.array([1000.0, 3000.0, 2000.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    target = np.array([6000.0, -25000.0, 100.0, 1.2, 0.25, 0.0, 0.0, 0.0])
    ref = run(a, target, 37)[-1]
    dyn.advance(x, a, target, np.zeros(3), 37)
    assert np.allclose(a, ref, rtol=1e-14, atol=1e-12)


def test_state_array_round_trip():
    a = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.0, 0.0, 0.0])
    assert np.array_equal(state_to_array(array_to_state(a)), a)
