"""Sigma-pi network (paper §4.2.3, Eq. 33-42; design.md §4.4)."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from autopilot.control.sigma_pi import NetworkParams, SigmaPiNetwork, lyapunov_P


@pytest.mark.parametrize("kp,kd", [(0.9, 1.4), (2.0, 0.5), (10.0, 6.0)])
def test_P_of_eq41_solves_the_lyapunov_equation(kp, kd):
    A = np.array([[0.0, 1.0], [-kp, -kd]])
    P = lyapunov_P(kp, kd)
    assert np.allclose(A.T @ P + P @ A, -np.eye(2), atol=1e-12)
    assert np.allclose(P, solve_continuous_lyapunov(A.T, -np.eye(2)), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_basis_is_the_raveled_outer_product_in_kron_order():
    net = SigmaPiNetwork(NetworkParams(bias=False), 0.9, 1.4)
    e, rp, F, pos = 0.3, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)
    beta = net.basis(e, rp, F, pos)
    c1 = np.array([0.1, e, e * e])
    c2 = 0.01 * np.array([*rp, *F])
    c3 = np.array(pos)
    assert beta.shape == (54,)
    assert np.allclose(beta, np.kron(np.kron(c1, c2), c3))


def test_bias_appends_a_one_to_c3_so_beta_is_nonzero_at_the_origin():
    net = SigmaPiNetwork(NetworkParams(bias=True), 0.9, 1.4)
    beta = net.basis(0.1, (0.0, 0.0, 0.0), (0.0, 0.0, 49.0), (0.0, 0.0, 0.0))
    assert beta.shape == (72,) and np.any(beta != 0)
    net0 = SigmaPiNetwork(NetworkParams(bias=False), 0.9, 1.4)
    assert not np.any(net0.basis(0.1, (0.0, 0.0, 0.0), (0.0, 0.0, 49.0), (0.0, 0.0, 0.0)))


def _double_integrator(params: NetworkParams, delta: float, T: float = 60.0, dt: float = 0.01):
    """ÿ = u + Δ with u = v = ÿ_rm + k_p e + k_d ė − v_ad, y_rm ≡ 0 (hover)."""
    kp, kd = 0.9, 1.4
    net = SigmaPiNetwork(params, kp, kd)
    y = vy = 0.0
    ys, vads = [], []
    for _ in range(int(T / dt)):
        e0, e1 = -y, -vy
        beta = net.basis(e0, (0.0, 0.0, 2.0), (0.0, 0.0, 49.05), (0.0, y, 2.0))
        v_ad = net.output(beta)
        v = kp * e0 + kd * e1 - v_ad
        net.update(e0, e1, dt)
        vy += (v + delta) * dt
        y += vy * dt
        ys.append(y)
        vads.append(v_ad)
    return np.array(ys), np.array(vads)


def test_a_constant_plus_y_disturbance_drives_v_ad_toward_it():
    delta = 0.5
    ys_on, vads = _double_integrator(NetworkParams(), delta)
    ys_off, _ = _double_integrator(NetworkParams(enabled=False), delta)
    assert vads[-1] > 0.5 * delta          # v_ad moved toward +Δ
    assert abs(vads[-1] - delta) < abs(0.0 - delta)
    # and it removes most of the steady offset the PD alone leaves (Δ/k_p = 0.56 m)
    assert ys_off[-1] == pytest.approx(delta / 0.9, rel=0.02)
    assert abs(ys_on[-1]) < 0.3 * abs(ys_off[-1])


def test_network_off_gives_zero_output_and_frozen_weights():
    net = SigmaPiNetwork(NetworkParams(enabled=False), 0.9, 1.4)
    beta = net.basis(1.0, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    assert net.output(beta) == 0.0
    assert not net.update(1.0, 1.0, 0.01)
    assert not np.any(net.W)


def test_dead_zone_stops_learning_for_small_errors():
    net = SigmaPiNetwork(NetworkParams(e0=1e-2), 0.9, 1.4)
    net.output(net.basis(0.01, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0)))
    assert not net.update(0.01, 0.0, 0.01)
    assert net.update(1.0, 0.0, 0.01)


def test_weight_norm_and_output_are_bounded():
    p = NetworkParams(gamma=1e6, w_max=2.0, v_max=0.7)
    net = SigmaPiNetwork(p, 0.9, 1.4)
    beta = net.basis(1.0, (5.0, 5.0, 5.0), (10.0, 0.0, 50.0), (5.0, 5.0, 5.0))
    for _ in range(20):
        net.output(beta)
        net.update(-3.0, -3.0, 0.01)
    assert np.linalg.norm(net.W) <= 2.0 + 1e-9
    assert abs(net.output(beta)) <= 0.7


def test_normalised_update_is_smaller_by_one_plus_beta_squared():
    beta_args = (0.5, (2.0, 3.0, 4.0), (1.0, 0.0, 49.0), (2.0, 3.0, 4.0))
    a = SigmaPiNetwork(NetworkParams(normalise=False, kappa=0.0), 0.9, 1.4)
    b = SigmaPiNetwork(NetworkParams(normalise=True, kappa=0.0), 0.9, 1.4)
    for n in (a, b):
        n.output(n.basis(*beta_args))
        n.update(0.5, 0.1, 0.01)
    bb = float(a.beta @ a.beta)
    assert np.allclose(b.W * (1 + bb), a.W)


@pytest.mark.parametrize("bias,normalise", [(True, False), (False, False), (True, True)])
def test_compiled_step_equals_basis_output_update(bias, normalise):
    p = NetworkParams(bias=bias, normalise=normalise, gamma=50.0, w_max=0.5)
    a, b = SigmaPiNetwork(p, 0.9, 1.4), SigmaPiNetwork(p, 0.9, 1.4)
    rng = np.random.default_rng(7)
    for _ in range(300):
        e, ed = rng.normal(0, 0.3, 2)
        rp, F, pos = rng.normal(0, 3, 3), rng.normal(0, 20, 3), rng.normal(0, 3, 3)
        va = a.output(a.basis(e, rp, F, pos))
        a.update(e, ed, 0.01)
        vb = b.step(e, ed, rp, F, pos, 0.01)
        assert vb == pytest.approx(va, rel=1e-9, abs=1e-12)
    assert np.allclose(a.W, b.W, rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(b.W) <= 0.5 + 1e-9
