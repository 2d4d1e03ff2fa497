"""Requirements of the EKF's pure models (autopilot/estimation/models.py, align.py)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.estimation import models as M
from autopilot.estimation.align import align_stationary, aligned_covariance, triad
from autopilot.model.frames import (
    quat_conj,
    quat_from_euler,
    quat_from_rotvec,
    quat_mul,
    quat_to_R,
    w_from_ned,
)

G = 9.81
MAG_W = w_from_ned([0.21, 0.0, 0.43])
RNG = np.random.default_rng(7)


def nominal() -> np.ndarray:
    xn = np.zeros(M.N_NOM)
    xn[0:3] = [1.0, -2.0, 3.0]
    xn[3:6] = [0.5, -0.3, 0.2]
    xn[6:10] = quat_from_euler(0.2, -0.4, 1.1)
    xn[10:13] = [0.01, -0.02, 0.005]
    xn[13:16] = [0.05, 0.02, -0.04]
    return xn


def boxplus(xn, dx) -> np.ndarray:
    out = xn.copy()
    out[0:6] += dx[0:6]
    out[6:10] = quat_mul(xn[6:10], quat_from_rotvec(dx[6:9]))
    out[10:16] += dx[9:15]
    return out


def boxminus(xa, xb) -> np.ndarray:
    """xa ⊖ xb (15)."""
    dq = quat_mul(quat_conj(xb[6:10]), xa[6:10])
    dq = dq if dq[0] >= 0 else -dq
    return np.concatenate([xa[0:6] - xb[0:6], 2.0 * dq[1:4], xa[10:16] - xb[10:16]])


GYRO = np.array([0.3, -0.2, 0.5])
ACCEL = np.array([1.0, -0.5, 9.5])


def test_F_is_the_jacobian_of_the_nominal_propagation():
    dt, eps = 1e-3, 1e-7
    xn = nominal()
    F = M.F_matrix(xn, GYRO, ACCEL, dt)
    x1 = xn.copy()
    M.propagate_nominal(x1, GYRO, ACCEL, dt, G)
    num = np.zeros((15, 15))
    for j in range(15):
        dx = np.zeros(15)
        dx[j] = eps
        xp = boxplus(xn, dx)
        M.propagate_nominal(xp, GYRO, ACCEL, dt, G)
        num[:, j] = boxminus(xp, x1) / eps
    np.testing.assert_allclose(num, F, atol=5e-5)      # first order in dt: O(dt²) terms remain


def test_predict_kernel_equals_F_P_Ft_plus_Q_and_propagates_the_nominal_state():
    dt = 0.01
    xn = nominal()
    A = RNG.normal(size=(15, 15))
    P = A @ A.T * 1e-3
    qd = M.Q_diag(0.003, 0.03, 1e-4, 1e-3, dt)
    ref_P = M.F_matrix(xn, GYRO, ACCEL, dt) @ P @ M.F_matrix(xn, GYRO, ACCEL, dt).T + np.diag(qd)
    ref_x = xn.copy()
    M.propagate_nominal(ref_x, GYRO, ACCEL, dt, G)
    F, FP = np.zeros((15, 15)), np.zeros((15, 15))
    M.predict_kernel(xn, P, GYRO, ACCEL, dt, G, qd, F, FP)
    np.testing.assert_allclose(P, ref_P, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(xn, ref_x, atol=1e-15)
    assert np.allclose(P, P.T)


def test_nominal_propagation_at_rest_level_stays_put():
    xn = np.zeros(M.N_NOM)
    xn[6] = 1.0
    for _ in range(100):
        M.propagate_nominal(xn, np.zeros(3), np.array([0.0, 0.0, G]), 0.01, G)
    np.testing.assert_allclose(xn[0:6], 0.0, atol=1e-12)


@pytest.mark.parametrize("dt_off", [0.0, -0.01])
def test_mag_and_fix_jacobians_match_finite_differences(dt_off):
    eps = 1e-7
    xn = nominal()
    for h, H in ((lambda x: M.h_mag(x, MAG_W, GYRO, dt_off), M.H_mag(xn, MAG_W, GYRO, dt_off)),
                 (lambda x: M.h_fix(x, dt_off), M.H_fix(xn, dt_off)),
                 (lambda x: M.h_baro(x, dt_off), M.H_baro(xn, dt_off))):
        num = np.column_stack([(h(boxplus(xn, e * eps)) - h(xn)) / eps for e in np.eye(15)])
        np.testing.assert_allclose(num, H, atol=2e-5)


def test_h_mag_is_the_world_field_seen_in_the_body():
    xn = nominal()
    np.testing.assert_allclose(M.h_mag(xn, MAG_W), quat_to_R(xn[6:10]).T @ MAG_W)


def _textbook(xn, P, H, z, h, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    y = z - h
    IKH = np.eye(15) - K @ H
    Pn = IKH @ P @ IKH.T + K @ R @ K.T
    dx = K @ y
    G_ = M.reset_jacobian(dx[6:9])
    return boxplus(xn, dx), G_ @ Pn @ G_.T, float(y @ np.linalg.solve(S, y))


def test_fuse_kernels_equal_the_textbook_joseph_update_with_reset():
    xn = nominal()
    A = RNG.normal(size=(15, 15))
    P0 = A @ A.T * 1e-4 + np.eye(15) * 1e-6
    out = np.zeros(2)
    z = xn[0:3] + [0.01, -0.02, 0.005]
    x_ref, P_ref, nis = _textbook(xn, P0, M.H_fix(xn, -0.01), z, M.h_fix(xn, -0.01), np.eye(3) * 1e-4)
    x, P = xn.copy(), P0.copy()
    M.fuse_fix(x, P, z, np.full(3, 1e-4), -0.01, 1e9, out)
    assert out[1] == 1.0 and out[0] == pytest.approx(nis)
    np.testing.assert_allclose(P, P_ref, rtol=1e-9, atol=1e-16)
    np.testing.assert_allclose(x, x_ref, atol=1e-12)
    zm = M.h_mag(xn, MAG_W, GYRO, -0.01) + [0.002, -0.001, 0.003]
    x_ref, P_ref, nis = _textbook(xn, P0, M.H_mag(xn, MAG_W, GYRO, -0.01), zm,
                                  M.h_mag(xn, MAG_W, GYRO, -0.01), np.eye(3) * 9e-6)
    x, P = xn.copy(), P0.copy()
    M.fuse_mag(x, P, zm, MAG_W, 9e-6, GYRO, -0.01, 1e9, out)
    assert out[0] == pytest.approx(nis)
    np.testing.assert_allclose(P, P_ref, rtol=1e-9, atol=1e-16)
    np.testing.assert_allclose(x, x_ref, atol=1e-12)
    assert np.linalg.norm(x[6:10]) == pytest.approx(1.0, abs=1e-14)


def test_a_gated_out_measurement_changes_nothing():
    xn = nominal()
    P = np.eye(15) * 1e-4
    x, P1, out = xn.copy(), P.copy(), np.zeros(2)
    M.fuse_fix(x, P1, xn[0:3] + [1.0, 0.0, 0.0], np.full(3, 1e-4), 0.0, 21.1, out)
    assert out[1] == 0.0 and out[0] > 21.1
    np.testing.assert_array_equal(x, xn)
    np.testing.assert_array_equal(P1, P)


def test_triad_recovers_a_rotation_from_exact_vectors():
    R = quat_to_R(quat_from_euler(0.3, -0.7, 2.0))
    up = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(triad(R.T @ up, R.T @ MAG_W, up, MAG_W), R, atol=1e-12)


def test_alignment_covariance_is_symmetric_positive_definite_and_ties_tilt_to_accel_bias():
    q = quat_from_euler(0.1, -0.2, 0.5)
    R = quat_to_R(q)
    n = 100
    f = np.tile(R.T @ [0.0, 0.0, G], (n, 1))
    m = np.tile(R.T @ MAG_W, (n, 1))
    al = align_stationary(np.zeros((n, 3)), f, m, MAG_W, G)
    np.testing.assert_allclose(quat_to_R(al.q_WB), R, atol=1e-12)
    P = aligned_covariance(al, 0.1, 0.05, 0.02, 0.05, 0.003, 0.03)
    assert np.allclose(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    # the horizontal accel bias and the tilt error are (almost) fully correlated
    c = P[6, 13] / np.sqrt(P[6, 6] * P[13, 13])
    assert abs(c) > 0.5
