"""Sigma-pi adaptive network for the lateral loop (paper §4.2.3, Eq. 33-42; design.md §4.4).

Output and basis::

    v_ad = Wᵀ β,   β = c1 ⊗ c2 ⊗ c3  (outer product raveled; same order as np.kron)
    c1 = (0.1, e, e²),  c2 = 0.01 (x_d, y_d, z_d, X, Y, Z),  c3 = (x0, y0, z0[, 1])

e = y_rm − y0 is the lateral tracking error. As printed, β vanishes at the origin (c3 = 0);
``bias`` appends a constant 1 to c3 (3·6·4 = 72 weights instead of 54).

Update law (Lyapunov-based, dead zone e0, e-modification κ)::

    Ẇ = −Γ (β (εᵀPB) + κ |εᵀPB| W)     when εᵀPε > e0, else 0
    ε = (y_rm − y, ẏ_rm − ẏ),  B = (0, 1)ᵀ,  ε̇ = A ε + B (v_ad − Δ)

integrated by forward Euler over the loop step. ``normalise`` divides the update by
(1 + βᵀβ) (the standard remedy for inputs that scale with position and force). The weight
vector is projected onto ‖W‖ ≤ W_max after each step and v_ad is clipped to ±v_max.

P solves Aᵀ P + P A = −I for A = [[0, 1], [−k_p, −k_d]] (paper Eq. 41, closed form in
:func:`lyapunov_P`). With this sign a persistent +y disturbance drives v_ad toward it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["NetworkParams", "SigmaPiNetwork", "lyapunov_P"]


def lyapunov_P(k_p: float, k_d: float) -> np.ndarray:
    """P of paper Eq. 41: the solution of Aᵀ P + P A = −I, A = [[0, 1], [−k_p, −k_d]].

    P = [[k_d/(2k_p) + k_p/(2k_d) (1 + 1/k_p), 1/(2k_p)], [1/(2k_p), (1 + 1/k_p)/(2k_d)]]
    """
    if k_p <= 0 or k_d <= 0:
        raise ValueError(f"k_p and k_d must be > 0 for a Hurwitz A, got {k_p}, {k_d}")
    p11 = k_d / (2 * k_p) + k_p / (2 * k_d) * (1 + 1 / k_p)
    p12 = 1 / (2 * k_p)
    p22 = (1 + 1 / k_p) / (2 * k_d)
    return np.array([[p11, p12], [p12, p22]])


@dataclass(frozen=True, slots=True)
class NetworkParams:
    """Network tunables (design.md §4.5 defaults).

    enabled : False makes v_ad ≡ 0 and freezes W.
    gamma : learning rate Γ [-]; e0 : dead zone on εᵀPε [m²]; kappa : e-modification κ [-].
    w_max : bound on ‖W‖ [-]; v_max : bound on |v_ad| [m/s²].
    bias : append a constant 1 to c3; normalise : divide the update by (1 + βᵀβ).
    """

    enabled: bool = True
    gamma: float = 5.0
    e0: float = 1e-4
    kappa: float = 0.01
    w_max: float = 50.0
    v_max: float = 3.0
    bias: bool = True
    normalise: bool = False


class SigmaPiNetwork:
    """The weights W and the update law.

    Parameters
    ----------
    params : NetworkParams
    k_p, k_d : float
        Lateral PD gains defining A and hence P.
    """

    def __init__(self, params: NetworkParams, k_p: float, k_d: float):
        self.params = params
        self.P = lyapunov_P(k_p, k_d)
        self._p11, self._p12, self._p22 = float(self.P[0, 0]), float(self.P[0, 1]), float(self.P[1, 1])
        self.n_c3 = 4 if params.bias else 3
        self.n_weights = 3 * 6 * self.n_c3
        self.reset()

    def reset(self) -> None:
        """Zero the weights."""
        self.W = np.zeros(self.n_weights)
        self.beta = np.zeros(self.n_weights)
        self._c = np.zeros(9)

    def basis(self, e: float, ref_pos, forces, pos) -> np.ndarray:
        """β (n_weights,) from e [m], (x_d, y_d, z_d) [m], (X, Y, Z) [N], (x0, y0, z0) [m].

        Same order as kron(kron(c1, c2), c3); the factor 0.01 of c2 is folded into c1.
        """
        if self.n_c3 == 4:
            c3 = np.array((pos[0], pos[1], pos[2], 1.0))
        else:
            c3 = np.array((pos[0], pos[1], pos[2]))
        c23 = np.array((ref_pos[0], ref_pos[1], ref_pos[2], forces[0], forces[1], forces[2]))[:, None] * c3
        c1 = np.array((0.001, 0.01 * e, 0.01 * e * e))  # 0.01 · (0.1, e, e²)
        return (c1[:, None] * c23.ravel()).ravel()

    def output(self, beta: np.ndarray) -> float:
        """v_ad = Wᵀβ clipped to ±v_max [m/s²]; 0 when disabled."""
        self.beta = beta
        if not self.params.enabled:
            return 0.0
        v = float(self.W.dot(beta))
        vm = self.params.v_max
        return max(-vm, min(vm, v))

    def update(self, eps0: float, eps1: float, dt_s: float) -> bool:
        """One Euler step of the update law with ε = (eps0, eps1); returns True if W moved."""
        p = self.params
        if not p.enabled:
            return False
        eps_P_eps = self._p11 * eps0 * eps0 + 2.0 * self._p12 * eps0 * eps1 + self._p22 * eps1 * eps1
        if eps_P_eps <= p.e0:  # dead zone
            return False
        s = eps0 * self._p12 + eps1 * self._p22  # εᵀ P B
        beta = self.beta
        gain = p.gamma * dt_s
        if p.normalise:
            gain /= 1.0 + float(beta.dot(beta))
        # W ← W − Γ dt (β εᵀPB + κ |εᵀPB| W), written as two scaled vectors
        W = (1.0 - gain * p.kappa * abs(s)) * self.W - (gain * s) * beta
        n2 = float(W.dot(W))
        if n2 > p.w_max * p.w_max:  # projection onto ‖W‖ ≤ W_max
            W *= p.w_max / math.sqrt(n2)
        self.W = W
        return True

    def step(self, e: float, e_dot: float, ref_pos, forces, pos, dt_s: float) -> float:
        """:meth:`basis`, :meth:`output` and :meth:`update` in one compiled call (the hot path).

        ``e``, ``e_dot`` are ε = (y_rm − y, ẏ_rm − ẏ); the output uses the weights before the
        update, as the three-call sequence does. Returns v_ad [m/s²] (0 when disabled).
        """
        p = self.params
        if not p.enabled:
            return 0.0
        c = self._c
        c[0], c[1], c[2] = ref_pos[0], ref_pos[1], ref_pos[2]
        c[3], c[4], c[5] = forces[0], forces[1], forces[2]
        c[6], c[7], c[8] = pos[0], pos[1], pos[2]
        return _network_step(self.W, self.beta, c, e, e_dot, self.n_c3 == 4, p.gamma * dt_s, p.kappa,
                             p.w_max, p.v_max, p.e0, self._p11, self._p12, self._p22, p.normalise)


@njit(cache=True)
def _network_step(W, beta, c, e, e_dot, bias, gain, kappa, w_max, v_max, e0, p11, p12, p22,
                  normalise):  # pragma: no cover - compiled by numba
    """Fill β, return clip(Wᵀβ), then update W in place (see the module docstring)."""
    c1 = (0.001, 0.01 * e, 0.01 * e * e)
    n3 = 4 if bias else 3
    k = 0
    v = 0.0
    bb = 0.0
    for i in range(3):
        for j in range(6):
            a = c1[i] * c[j]
            for m in range(n3):
                b = a * (c[6 + m] if m < 3 else 1.0)
                beta[k] = b
                v += W[k] * b
                bb += b * b
                k += 1
    v = max(-v_max, min(v_max, v))
    if p11 * e * e + 2.0 * p12 * e * e_dot + p22 * e_dot * e_dot <= e0:
        return v
    s = e * p12 + e_dot * p22
    if normalise:
        gain /= 1.0 + bb
    decay = 1.0 - gain * kappa * abs(s)
    gs = gain * s
    n2 = 0.0
    for k in range(W.shape[0]):
        W[k] = decay * W[k] - gs * beta[k]
        n2 += W[k] * W[k]
    if n2 > w_max * w_max:
        r = w_max / math.sqrt(n2)
        for k in range(W.shape[0]):
            W[k] *= r
    return v
