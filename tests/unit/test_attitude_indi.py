"""Attitude INDI (paper §4.1, Eq. 14-21; design.md §4.2)."""

import math

import numpy as np
import pytest

from autopilot.control.actuator_model import ActuatorModel
from autopilot.control.allocation import AllocationLimits, Allocator
from autopilot.control.attitude_indi import AttitudeGains, AttitudeIndi
from autopilot.control.filters import LowPass2
from autopilot.model.airframe import Airframe
from autopilot.model.frames import euler_rate_matrix, euler_rate_matrix_inv, wrap_pi_pos

GAINS = AttitudeGains(kp=(2.9, 2.0, 4.8), kd=(16.0, 13.3, 16.0))


@pytest.fixture(scope="module")
def af():
    return Airframe.from_yaml()


def test_psi_error_is_wrapped():
    assert wrap_pi_pos(math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
    assert wrap_pi_pos(-math.pi) == pytest.approx(math.pi)
    assert wrap_pi_pos(7.0) == pytest.approx(7.0 - 2 * math.pi)
    att = AttitudeIndi(np.eye(3), GAINS)
    a = att.angular_accel_des((0.0, 0.0, 3.1), np.zeros(3), (0.0, 0.0, -3.1), (0, 0, 0), (0, 0, 0))
    assert a[2] > 0  # the short way round: +0.083 rad, not −6.2


def test_cascade_law_at_level_attitude_matches_table2_reading():
    att = AttitudeIndi(np.eye(3), GAINS)
    a = att.angular_accel_des((0.1, -0.05, 0.2), np.zeros(3), (0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0))
    # at rest: ϑ̈ = K_D K_P (ϑ_d − ϑ), mapped by J⁻¹ (≈ I near level)
    acc = np.array([16 * 2.9 * -0.1, 13.3 * 2.0 * 0.05, 16 * 4.8 * -0.2])
    assert np.allclose(a, euler_rate_matrix_inv(0.1, -0.05) @ acc, atol=1e-12)


def test_body_accel_reproduces_the_desired_euler_accel_including_jdot():
    rng = np.random.default_rng(3)
    att = AttitudeIndi(np.eye(3), GAINS)
    for _ in range(20):
        eul = rng.uniform(-0.8, 0.8, 3)
        om = rng.normal(0, 0.5, 3)
        wdot = np.array(att.angular_accel_des(eul, om, eul, euler_rate_matrix(eul[0], eul[1]) @ om,
                                              (0.3, -0.2, 0.1)))
        # with zero errors ϑ̈_des = ϑ̈_d; check d/dt(J Ω) = J̇ Ω + J Ω̇ by finite differences
        h = 1e-6
        ed = euler_rate_matrix(eul[0], eul[1]) @ om

        def euler_rate(e, w):
            return euler_rate_matrix(e[0], e[1]) @ w
        e2, w2 = eul + h * ed, om + h * wdot
        e1, w1 = eul - h * ed, om - h * wdot
        ddot = (euler_rate(e2, w2) - euler_rate(e1, w1)) / (2 * h)
        assert np.allclose(ddot, (0.3, -0.2, 0.1), atol=1e-6)


def test_moment_law_is_tau0_plus_inertia_times_increment(af):
    att = AttitudeIndi(af.inertia, GAINS)
    tau = att.moment((1.0, 2.0, 3.0), (0.5, -1.0, 0.0), (0.1, 0.2, 0.3))
    assert np.allclose(tau, np.array([0.1, 0.2, 0.3]) + af.inertia @ np.array([0.5, 3.0, 3.0]))


def _rigid_body_run(af, tau_dist_B, n_steps=120, k_step=40, dt=0.01, substeps=10):
    """Rotational rigid body I Ω̇ = τ_act + τ_dist − Ω × IΩ, actuators as the model, hover forces."""
    I, Iinv = af.inertia, af.inertia_inv
    alloc = Allocator(af, AllocationLimits())
    att = AttitudeIndi(I, GAINS)
    filt = LowPass2(10.0, dt, 6)
    model = ActuatorModel(af, dt)       # the controller's model
    truth = ActuatorModel(af, dt / substeps)  # the "real" actuators
    hover = alloc.allocate(np.array([0.0, 0.0, 0.0, 0.0, af.mass * af.gravity]))
    for m in (model, truth):
        from autopilot.model.datatypes import ActuatorState
        m.reset(ActuatorState(hover.omega1, hover.omega2, hover.omega3, hover.alpha1, hover.alpha3))
    cmd = (hover.omega1, hover.omega2, hover.omega3, hover.alpha1, hover.alpha3)
    filt.reset(np.concatenate([np.zeros(3), model.v[:3]]))
    om = np.zeros(3)
    eul = np.zeros(3)
    log = []
    for k in range(n_steps):
        dist = np.asarray(tau_dist_B) if k >= k_step else np.zeros(3)
        v_model = model.step(*cmd)
        filt.update(np.concatenate([om, v_model[:3]]))
        wd0 = filt.derivative()[:3]
        tau0 = filt.output[3:6]
        wdes = att.angular_accel_des(tuple(eul), om, (0, 0, 0), (0, 0, 0), (0, 0, 0))
        tau = att.moment(wdes, wd0, tau0)
        res = alloc.allocate(np.array([*tau, 0.0, af.mass * af.gravity]))
        cmd = (res.omega1, res.omega2, res.omega3, res.alpha1, res.alpha3)
        wdot_end = None
        for _ in range(substeps):
            v_true = truth.step(*cmd)
            wdot_end = Iinv @ (v_true[:3] + dist - np.cross(om, I @ om))
            om = om + wdot_end * dt / substeps
            eul = eul + euler_rate_matrix(*eul[:2]) @ om * dt / substeps
        log.append((np.array(wdot_end), np.array(wdes), v_true[:3] + dist))
    return log


def test_a_step_disturbance_moment_is_cancelled_within_a_few_steps(af):
    dist = np.array([0.0, 0.3, 0.0])  # 0.3 N·m of pitch, ~ 2 rad/s² on Iyy
    log = _rigid_body_run(af, dist)
    k0 = 40
    err = np.array([np.linalg.norm(a - d) for a, d, _ in log])
    jump = err[k0]
    assert jump > 1.0  # the disturbance does show
    # within 15 steps the angular acceleration has met its command (to 5 % of the jump) ...
    assert np.min(err[k0 + 5:k0 + 15]) < 0.05 * jump
    # ... and from 10 steps on it stays within 20 % of the jump (tracking the PD's response)
    assert np.max(err[k0 + 10:k0 + 40]) < 0.2 * jump
    # and the actuators supply the opposite moment: net moment back near what the PD asks
    net = np.array([n for *_, n in log])
    assert abs(net[-1, 1]) < 0.05 * abs(dist[1])


def test_without_disturbance_the_hover_is_an_equilibrium(af):
    log = _rigid_body_run(af, np.zeros(3), n_steps=60)
    assert max(np.linalg.norm(a) for a, *_ in log) < 1e-9
