"""The network on one frozen QP: (61) integrated to equilibrium, or (62) over a fixed time."""

from __future__ import annotations

import numpy as np
from numba import njit

from .field import field_work, network_field
from .perturbation import N_WAVES, perturbation_field

__all__ = ["network_relax", "euler_step_size"]


def euler_step_size(
    gamma: float, W: np.ndarray, C: np.ndarray, safety: float = 0.5, A: np.ndarray | None = None
) -> float:
    """An explicit-Euler step [s] that is stable for the network: safety / (γ (1 + ‖W‖ + ‖C‖)²).

    With inequality rows ``A`` (P, N), C is [C; A] (the constraint block of M).
    """
    K = C if A is None or A.shape[0] == 0 else np.vstack([C, A])
    L = 1.0 + np.linalg.norm(W, 2) + np.linalg.norm(K, 2)
    return float(safety / (gamma * L * L))


@njit(cache=True)
def _state_scale(x, eta, ineq=None):
    """max(1, ‖u‖∞) for u = [x; η] (or [x; η; μ] with ``ineq``)."""
    scale = 1.0
    for i in range(x.shape[0]):
        scale = max(scale, abs(x[i]))
    for r in range(eta.shape[0]):
        scale = max(scale, abs(eta[r]))
    if ineq is not None:
        for k in range(ineq.mu.shape[0]):
            scale = max(scale, abs(ineq.mu[k]))
    return scale


@njit(cache=True)
def network_relax(C, terms, net, sp, pert, dt, tol, max_steps, x, eta, ineq=None):
    """Integrate (61), or (62) if ``pert.perturbed``, on a frozen QP from (x, eta) by explicit Euler.

    The QP is C (M, N) with ``terms`` (:class:`ndso.scheme.terms.QPTerms`); ``net``:
    :class:`ndso.network.field.NetworkParams`; ``sp``: :class:`ndso.scheme.terms.Sparsity`;
    ``pert``: :class:`ndso.network.perturbation.PerturbationTable`; dt [s] the step.
    Returns (steps, ‖e‖∞ / max(1, ‖u‖∞)). (61) stops once ‖e‖∞ ≤ tol·max(1, ‖u‖∞): the tolerance
    is relative to the state because round-off alone leaves ‖e‖ ≈ 1e-16·‖u‖. (62) never settles
    (ΔS keeps pushing it), so it runs all ``max_steps``; network time starts at 0. ``ineq``
    (optional :class:`ndso.network.field.InequalityTerms`): rows Ax ≤ b, their multipliers
    ``ineq.mu`` integrated with (x, η).
    """
    n = x.shape[0]
    m = eta.shape[0]
    work = field_work(n, m)
    waves = np.empty(N_WAVES)
    err = 0.0
    for k in range(max_steps):
        err = network_field(x, eta, C, net, sp, terms, work, ineq)
        if pert.perturbed:
            perturbation_field(k * dt, net.gamma, work, pert, waves, ineq)
        elif k % 64 == 0 or err <= tol:
            scale = _state_scale(x, eta, ineq)
            if err <= tol * scale:
                return k, err / scale
        for i in range(n):
            x[i] += dt * work.dx[i]
        for r in range(m):
            eta[r] += dt * work.deta[r]
        if ineq is not None:
            for r in range(ineq.mu.shape[0]):
                ineq.mu[r] += dt * ineq.dmu[r]
    return max_steps, err / _state_scale(x, eta, ineq)
