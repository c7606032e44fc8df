"""The LVI-PDNN vector field (61): u̇ = γ (I + Mᵀ)(P_Ω(u − (Mu + q)) − u).

u = [x; η] with x = θ̈ (N,) and η (M,) the multipliers of the task equality;
M = [[W, −Cᵀ], [C, 0]], q = [d; −h], Ω = {ζ⁻ ≤ x ≤ ζ⁺, |η| ≤ ϖ} (docs/equations.md,
"The LVI and the primal-dual network"). The perturbed field (62) adds
:func:`ndso.network.perturbation.perturbation_field`.

With general inequalities Ax ≤ b (:class:`InequalityTerms`, ndso's extension) the state is
u = [x; η; μ], M = [[W, −Cᵀ, Aᵀ], [C, 0, 0], [−A, 0, 0]], q = [d; −h; b] and μ ∈ [0, ϖ]
(docs/equations.md, "General inequalities"); without them the field is exactly (61).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

#: Default upper bound of the inequality multipliers μ: the scheme's default ϖ = 1e10 (stands in for +∞).
MU_MAX = 1e10

__all__ = ["MU_MAX", "projection_side", "NetworkParams", "FieldWork", "InequalityTerms",
           "field_work", "inequality_terms", "network_field"]  # fmt: skip


@njit(cache=True, inline="always")
def projection_side(z, u, lo, hi):
    """(side, e) of one entry of P_Ω: side −1 / +1 where z = u − (Mu + q) is clamped to lo / hi, else 0;
    e = P_[lo, hi](z) − u, the entry's projection error (the implicit steps' active set and ‖e‖∞)."""
    if z < lo:
        return -1, lo - u
    if z > hi:
        return 1, hi - u
    return 0, z - u


class NetworkParams(NamedTuple):
    """The network's constants: W (N, N), the gain γ [1/s], ϖ the bound on |η|, and μ's upper bound.

    ``mu_max``: the bound of the inequality multipliers, the scheme's ϖ (``varpi`` is that too,
    except in a coupled run with avoidance rows, where |η| has the tighter
    :data:`ndso.network.rows.ETA_BOUND`): the implicit integration bounds μ by the same ϖ.
    """

    W: np.ndarray
    gamma: float
    varpi: float
    mu_max: float = MU_MAX


class FieldWork(NamedTuple):
    """The field's outputs: projection error e = (e_x (N,), e_eta (M,)) and u̇ = (dx, deta)."""

    e_x: np.ndarray
    e_eta: np.ndarray
    dx: np.ndarray
    deta: np.ndarray


class InequalityTerms(NamedTuple):
    """The rows Ax ≤ b of the network (A (P, N), b (P,)), its multipliers μ (P,) and their field.

    ``mu`` is part of the network state (read by the field, advanced by the integrator);
    ``e_mu`` (P,) and ``dmu`` (P,) are written by :func:`network_field`: the projection error
    P_[0, ϖ](μ + Ax − b) − μ and μ̇.
    """

    A: np.ndarray
    b: np.ndarray
    mu: np.ndarray
    e_mu: np.ndarray
    dmu: np.ndarray


def inequality_terms(A: np.ndarray, b: np.ndarray, mu: np.ndarray) -> InequalityTerms:
    """An :class:`InequalityTerms` for rows A (P, N), b (P,) and the multipliers ``mu`` (P,), updated in place."""
    p = b.shape[0]
    return InequalityTerms(np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(b, dtype=float), mu,
                           np.zeros(p), np.zeros(p))  # fmt: skip


@njit(cache=True)
def field_work(n, m):
    """An uninitialised :class:`FieldWork` for N = n, M = m."""
    return FieldWork(np.empty(n), np.empty(m), np.empty(n), np.empty(m))


@njit(cache=True)
def network_field(x, eta, C, net, sp, terms, work, ineq=None):
    """Evaluate (61) at u = [x; η] for the QP with matrix C and vectors ``terms``; return ‖e‖∞.

    ``net``: :class:`NetworkParams`; ``sp``: :class:`ndso.scheme.terms.Sparsity` of W and C;
    ``terms``: :class:`ndso.scheme.terms.QPTerms` (d, h, ζ⁻, ζ⁺). Writes e and u̇ into ``work``;
    ‖e‖∞ is the network's distance from equilibrium. ``ineq`` (optional
    :class:`InequalityTerms`): the rows Ax ≤ b, u = [x; η; μ]; μ's error and μ̇ go into
    ``ineq``. Omitted, the branches are compiled out and the field is (61) exactly. μ's bound
    is ``net.mu_max`` (the scheme's ϖ); η's is ``net.varpi`` (a coupled run with avoidance
    rows bounds η tighter, :data:`ndso.network.rows.ETA_BOUND`).
    """
    n = x.shape[0]
    m = eta.shape[0]
    W, gamma, varpi = net.W, net.gamma, net.varpi
    w_diag, diag, rlo, rhi, clo, chi = sp.w_diag, sp.diag, sp.rlo, sp.rhi, sp.clo, sp.chi
    d, h, lo, hi = terms.d, terms.h, terms.lower, terms.upper
    e_x, e_eta, dx_out, deta_out = work.e_x, work.e_eta, work.dx, work.deta
    err = 0.0
    for i in range(n):
        if diag:
            mu = w_diag[i] * x[i]
        else:
            mu = 0.0
            for j in range(n):
                mu += W[i, j] * x[j]
        for r in range(clo[i], chi[i]):
            mu -= C[r, i] * eta[r]
        if ineq is not None:  # + Aᵀμ
            for k in range(ineq.b.shape[0]):
                mu += ineq.A[k, i] * ineq.mu[k]
        v = x[i] - (mu + d[i])
        v = min(max(v, lo[i]), hi[i])
        e_x[i] = v - x[i]
        err = max(err, abs(e_x[i]))
    for r in range(m):
        cx = 0.0
        for i in range(rlo[r], rhi[r]):
            cx += C[r, i] * x[i]
        v = eta[r] - (cx - h[r])
        v = min(max(v, -varpi), varpi)
        e_eta[r] = v - eta[r]
        err = max(err, abs(e_eta[r]))
    if ineq is not None:  # e_μ = P_[0, ϖ](μ − (−Ax + b)) − μ
        for k in range(ineq.b.shape[0]):
            ax = 0.0
            for i in range(n):
                ax += ineq.A[k, i] * x[i]
            v = ineq.mu[k] + ax - ineq.b[k]
            v = min(max(v, 0.0), net.mu_max)
            ineq.e_mu[k] = v - ineq.mu[k]
            err = max(err, abs(ineq.e_mu[k]))
    # (I + Mᵀ) e with Mᵀ = [[Wᵀ, Cᵀ], [−C, 0]] (with inequalities [[Wᵀ, Cᵀ, −Aᵀ], [−C, 0, 0], [A, 0, 0]])
    for i in range(n):
        if diag:
            s = e_x[i] * (1.0 + w_diag[i])
        else:
            s = e_x[i]
            for j in range(n):
                s += W[j, i] * e_x[j]
        for r in range(clo[i], chi[i]):
            s += C[r, i] * e_eta[r]
        if ineq is not None:
            for k in range(ineq.b.shape[0]):
                s -= ineq.A[k, i] * ineq.e_mu[k]
        dx_out[i] = gamma * s
    for r in range(m):
        s = e_eta[r]
        for i in range(rlo[r], rhi[r]):
            s -= C[r, i] * e_x[i]
        deta_out[r] = gamma * s
    if ineq is not None:
        for k in range(ineq.b.shape[0]):
            s = ineq.e_mu[k]
            for i in range(n):
                s += ineq.A[k, i] * e_x[i]
            ineq.dmu[k] = gamma * s
    return err
