"""Frames: NED/FRD <-> paper-frame round trips and rotation conventions (design.md §2)."""

import math

import numpy as np
import pytest

from autopilot.model import frames as fr

rng = np.random.default_rng(7)
ANGLES = [tuple(rng.uniform([-3, -1.5, -3], [3, 1.5, 3])) for _ in range(25)]


def test_vector_round_trips_are_identity():
    v = rng.normal(size=(10, 3))
    assert np.array_equal(fr.w_from_ned(fr.ned_from_w(v)), v)
    assert np.array_equal(fr.b_from_frd(fr.frd_from_b(v)), v)
    assert np.allclose(fr.ned_from_w([1, 2, 3]), [1, -2, -3])


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_euler_quaternion_matrix_agree(phi, theta, psi):
    q = fr.quat_from_euler(phi, theta, psi)
    R = fr.R_from_euler(phi, theta, psi)
    assert np.allclose(fr.quat_to_R(q), R, atol=1e-12)
    assert np.allclose(fr.euler_from_quat(q), (phi, theta, psi), atol=1e-9)
    assert np.allclose(fr.euler_from_R(R), (phi, theta, psi), atol=1e-9)
    assert np.allclose(fr.quat_to_R(fr.R_to_quat(R)), R, atol=1e-12)


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_ned_attitude_is_conjugation_by_D(phi, theta, psi):
    R_WB = fr.R_from_euler(phi, theta, psi)
    R_NED = fr.D @ R_WB @ fr.D
    roll, pitch, yaw = fr.euler_ned_from_w(phi, theta, psi)
    assert np.allclose(fr.R_from_euler(roll, pitch, yaw), R_NED, atol=1e-12)
    q_ned = fr.quat_ned_from_w(fr.quat_from_euler(phi, theta, psi))
    assert np.allclose(fr.quat_to_R(q_ned), R_NED, atol=1e-12)
    assert np.allclose(fr.quat_w_from_ned(q_ned), fr.quat_from_euler(phi, theta, psi))
    assert np.allclose(fr.euler_w_from_ned(roll, pitch, yaw), (phi, theta, psi))
    # a body vector maps the same either way round
    v_B = rng.normal(size=3)
    assert np.allclose(fr.ned_from_w(R_WB @ v_B), R_NED @ fr.frd_from_b(v_B))


def test_first_row_of_R_WB_matches_paper_eq1():
    phi, theta, psi = 0.3, -0.2, 1.1
    sf, cf, st, ct, sp, cp = (math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                              math.sin(psi), math.cos(psi))
    R = fr.R_from_euler(phi, theta, psi)
    assert np.allclose(R[0], [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp])


def test_positive_theta_lowers_the_nose_and_positive_psi_turns_west():
    nose = fr.R_from_euler(0, 0.1, 0) @ [1, 0, 0]
    assert nose[2] < 0
    nose = fr.R_from_euler(0, 0, 0.1) @ [1, 0, 0]
    assert nose[1] > 0


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_euler_rate_matrix_and_inverse(phi, theta, psi):
    J = fr.euler_rate_matrix(phi, theta)
    assert np.allclose(J @ fr.euler_rate_matrix_inv(phi, theta), np.eye(3), atol=1e-9)


def test_euler_rates_match_quaternion_kinematics():
    phi, theta, psi = 0.2, 0.4, -0.7
    omega = np.array([0.3, -0.2, 0.5])
    dt = 1e-7
    q = fr.quat_from_euler(phi, theta, psi)
    q2 = fr.quat_mul(q, fr.quat_from_rotvec(omega * dt))
    rates = (np.array(fr.euler_from_quat(q2)) - [phi, theta, psi]) / dt
    assert np.allclose(rates, fr.euler_rate_matrix(phi, theta) @ omega, atol=1e-5)


def test_pitch_from_quat_is_euler_from_quat_theta_bit_for_bit():
    for q in np.random.default_rng(5).normal(size=(2000, 4)):
        q = (q / np.linalg.norm(q)).tolist()
        assert fr.pitch_from_quat(*q) == fr.euler_from_quat(q)[1]


def test_the_two_angle_wraps_differ_only_at_the_boundary():
    # [-pi, pi) for the generated headings, (-pi, pi] for the attitude controller's heading error
    assert fr.wrap_pi_neg(math.pi) == -math.pi and fr.wrap_pi_pos(math.pi) == math.pi
    assert fr.wrap_pi_neg(-math.pi) == -math.pi and fr.wrap_pi_pos(-math.pi) == math.pi
    assert fr.wrap_pi_neg(3 * math.pi) == -math.pi and fr.wrap_pi_pos(3 * math.pi) == math.pi
    rng = np.random.default_rng(7)
    for a in [*rng.uniform(-50.0, 50.0, 2000), *(k * math.pi for k in range(-9, 10)), 0.0, -0.0, 1e-300]:
        n, p = fr.wrap_pi_neg(a), fr.wrap_pi_pos(a)
        assert p == (math.pi if n == -math.pi else n), a
        assert -math.pi <= n <= math.pi and -math.pi < p <= math.pi
