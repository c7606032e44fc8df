"""The LVI-based primal-dual neural network (61) and its perturbed form (62)/(64)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .._validate import positive
from ..exceptions import ConfigError
from ..scheme import QP
from ..scheme.terms import network_field, perturbation_field, structure
from .base import QPSolution, Solver
from .exact import is_infeasible

#: ϖ, the stand-in for an infinite bound on the multipliers η (the paper's 1e10).
VARPI = 1e10

__all__ = ["LVIPDNNSolver", "PerturbedLVIPDNNSolver", "Perturbation", "network_step_size"]


def network_step_size(gamma: float, W: np.ndarray, C: np.ndarray, safety: float = 0.5) -> float:
    """An explicit-Euler step [s] that is stable for the network: safety / (γ (1 + ‖W‖ + ‖C‖)²)."""
    L = 1.0 + np.linalg.norm(W, 2) + np.linalg.norm(C, 2)
    return safety / (gamma * L * L)


@njit(cache=True)
def _state_scale(x, eta):
    """max(1, ‖u‖∞) for u = [x; η]."""
    scale = 1.0
    for i in range(x.shape[0]):
        scale = max(scale, abs(x[i]))
    for r in range(eta.shape[0]):
        scale = max(scale, abs(eta[r]))
    return scale


@njit(cache=True)
def network_relax(
    W, w_diag, diag, C, rlo, rhi, clo, chi, d, h, lo, hi, varpi, gamma, dt, tol, max_steps, x, eta, perturbed, D_amp,
    D_idx, S_amp, S_idx,
):  # fmt: skip
    """Integrate (61), or (62) if ``perturbed``, on a frozen QP from (x, eta) by explicit Euler.

    Returns (steps, ‖e‖∞ / max(1, ‖u‖∞)). (61) stops once ‖e‖∞ ≤ tol·max(1, ‖u‖∞): the tolerance
    is relative to the state because round-off alone leaves ‖e‖ ≈ 1e-16·‖u‖. (62) never settles
    (ΔS keeps pushing it), so it runs all ``max_steps``; network time starts at 0.
    """
    n = x.shape[0]
    m = eta.shape[0]
    e_x = np.empty(n)
    e_eta = np.empty(m)
    dx = np.empty(n)
    deta = np.empty(m)
    waves = np.empty(12)
    err = 0.0
    for k in range(max_steps):
        err = network_field(
            x, eta, W, w_diag, diag, C, rlo, rhi, clo, chi, d, h, lo, hi, varpi, gamma, e_x, e_eta, dx, deta
        )
        if perturbed:
            perturbation_field(k * dt, gamma, e_x, e_eta, D_amp, D_idx, S_amp, S_idx, waves, dx, deta)
        elif k % 64 == 0 or err <= tol:
            scale = _state_scale(x, eta)
            if err <= tol * scale:
                return k, err / scale
        for i in range(n):
            x[i] += dt * dx[i]
        for r in range(m):
            eta[r] += dt * deta[r]
    return max_steps, err / _state_scale(x, eta)


def perturbation_arrays(pert: Perturbation | None) -> tuple:
    """``(perturbed, D_amp, D_idx, S_amp, S_idx)`` as the compiled kernels take them.

    Without a perturbation the arrays are small placeholders the kernels never read.
    """
    if pert is None:
        return False, np.zeros((1, 1)), np.ones((1, 1), np.int64), np.zeros(1), np.ones(1, np.int64)
    return (True, *pert.arrays())


class LVIPDNNSolver(Solver):
    """The paper's network (61): u̇ = γ (I + Mᵀ)(P_Ω(u − (Mu + q)) − u), γ = 1e5 by default.

    In a simulation the network state u = [x; η] is integrated in continuous time together
    with the robot, starting from u(0) = 0 (the network at rest). :meth:`solve` runs the network
    on one frozen QP from ``warm_start`` (or 0) until the projection error ‖e‖∞ falls below
    ``tol``·(1 + ‖u‖∞) (its equilibrium is the QP's solution); a run that stops at ``max_steps``
    says so in its status and is flagged infeasible when the QP has no feasible point.
    """

    name = "lvi-pdnn"
    continuous = True

    def __init__(self, gamma: float = 1e5, tol: float = 1e-12, max_steps: int = 2_000_000):
        self.gamma = positive("gamma", gamma)
        self.tol = positive("tol", tol)
        if int(max_steps) < 1:
            raise ConfigError(f"max_steps must be at least 1, got {max_steps}")
        self.max_steps = int(max_steps)

    def options(self) -> dict:
        return {"gamma": self.gamma}

    def perturbation(self, n_state: int) -> Perturbation | None:
        return None

    def _start(self, qp: QP, warm_start: np.ndarray | None) -> tuple:
        """(x, η, Euler step, sparsity structure) to integrate the network on ``qp``."""
        n, m = qp.n_vars, qp.n_eq
        u = np.zeros(n + m)
        if warm_start is not None:
            w = np.asarray(warm_start, dtype=float)
            u[: min(len(w), n + m)] = w[: n + m]
        return u[:n].copy(), u[n:].copy(), network_step_size(self.gamma, qp.W, qp.C), structure(qp.W, qp.C)

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        x, eta, dt, (wd, dg, rlo, rhi, clo, chi) = self._start(qp, warm_start)
        steps, err = network_relax(
            qp.W, wd, dg, qp.C, rlo, rhi, clo, chi, qp.d, qp.h, qp.lower, qp.upper, VARPI, self.gamma, dt, self.tol,
            self.max_steps, x, eta, *perturbation_arrays(None),
        )  # fmt: skip
        x_box = np.clip(x, qp.lower, qp.upper)
        converged = err <= self.tol
        status = "ok" if converged else f"not converged (relative |e| = {err:.2e})"
        infeasible = not converged and is_infeasible(qp)
        return QPSolution(x_box, eta, int(steps), infeasible, qp.kkt_residual(x_box, eta), status)


class Perturbation:
    """ΔD (L×L) and ΔS (L) of (62), entries 0.1·v_a (v_c sin(v_b t) + (1 − v_c) cos(v_b t)) (64).

    v_a ∈ {−5..5}, v_b ∈ {1..5}, v_c ∈ {0, 1}, drawn once per entry, uniformly, from
    ``numpy.random.default_rng(seed)``: the same seed gives the same perturbation.
    """

    def __init__(self, size: int, seed: int):
        rng = np.random.default_rng(seed)
        self.seed = int(seed)
        self.D_amp = rng.integers(-5, 6, (size, size)).astype(np.float64)
        self.D_freq = rng.integers(1, 6, (size, size)).astype(np.int64)
        self.D_sin = rng.integers(0, 2, (size, size)).astype(np.int64)
        self.S_amp = rng.integers(-5, 6, size).astype(np.float64)
        self.S_freq = rng.integers(1, 6, size).astype(np.int64)
        self.S_sin = rng.integers(0, 2, size).astype(np.int64)

    def matrices(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(ΔD(t), ΔS(t)) as dense arrays (for inspection and tests)."""
        wave_D = np.where(self.D_sin == 1, np.sin(self.D_freq * t), np.cos(self.D_freq * t))
        wave_S = np.where(self.S_sin == 1, np.sin(self.S_freq * t), np.cos(self.S_freq * t))
        return 0.1 * self.D_amp * wave_D, 0.1 * self.S_amp * wave_S

    def arrays(self) -> tuple[np.ndarray, ...]:
        """``(D_amp, D_idx, S_amp, S_idx)`` as ``perturbation_field`` takes them: 0.1·v_a and the index
        of each entry's wave, v_b for sin(v_b t) (v_c = 1) or 6 + v_b for cos(v_b t) (v_c = 0)."""
        return (0.1 * self.D_amp, self.D_freq + 6 * (1 - self.D_sin), 0.1 * self.S_amp,
                self.S_freq + 6 * (1 - self.S_sin))  # fmt: skip


class PerturbedLVIPDNNSolver(LVIPDNNSolver):
    """The perturbed network (62): u̇ = γ (I + Mᵀ + ΔD)(P_Ω(u − (Mu + q)) − u) + ΔS, seeded."""

    name = "lvi-pdnn-perturbed"

    def __init__(self, seed: int = 0, gamma: float = 1e5, tol: float = 1e-12, max_steps: int = 2_000_000):
        super().__init__(gamma, tol, max_steps)
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)

    def options(self) -> dict:
        return {"gamma": self.gamma, "seed": self.seed}

    def perturbation(self, n_state: int) -> Perturbation:
        return Perturbation(n_state, self.seed)

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Integrate (62) over 1 ms of network time on a frozen QP and report the end state."""
        x, eta, dt, (wd, dg, rlo, rhi, clo, chi) = self._start(qp, warm_start)
        steps = int(np.ceil(1e-3 / dt))
        network_relax(
            qp.W, wd, dg, qp.C, rlo, rhi, clo, chi, qp.d, qp.h, qp.lower, qp.upper, VARPI, self.gamma, dt, 0.0, steps,
            x, eta, *perturbation_arrays(self.perturbation(qp.n_vars + qp.n_eq)),
        )  # fmt: skip
        x_box = np.clip(x, qp.lower, qp.upper)
        return QPSolution(x_box, eta, steps, False, qp.kkt_residual(x_box, eta), "ok")
