"""The LVI-based primal-dual neural network (61) and its perturbed form (62)/(64)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._validate import positive
from ..collision.monitor import Collision
from ..exceptions import ConfigError
from ..network.field import NetworkParams, inequality_terms
from ..network.integrate import NetworkIntegration, integrate_network
from ..network.perturbation import Perturbation, perturbation_table
from ..network.relax import euler_step_size, network_relax
from ..scheme import QP, VARPI, SchemeSettings
from ..scheme.terms import QPTerms, structure
from ..task import Task
from .base import ContinuousSolver, QPSolution, SolveStatus
from .exact import is_infeasible, violations

__all__ = ["LVIPDNNSolver", "PerturbedLVIPDNNSolver"]


class LVIPDNNSolver(ContinuousSolver):
    """The paper's network (61): u̇ = γ (I + Mᵀ)(P_Ω(u − (Mu + q)) − u), γ = 1e5 [1/s] by default.

    In a simulation the network state u = [x; η] is integrated in continuous time together
    with the robot, starting from u(0) = 0 (the network at rest), as ``network_integrator``,
    ``network_dt`` [s], ``kin_every`` and ``path_node_dt`` [s] say
    (:class:`ndso.network.integrate.NetworkIntegration`; default BDF2 at 200 µs).
    :meth:`solve` runs the network on one frozen QP from ``warm_start`` (or 0) by explicit Euler
    until the projection error ‖e‖∞ falls below ``tol``·max(1, ‖u‖∞) (its equilibrium is the QP's
    solution); a run that stops at ``max_steps`` says so in its status and is flagged infeasible
    when the QP has no feasible point. A QP with inequalities Ax ≤ b adds their multipliers μ to
    the state, u = [x; η; μ], projected onto [0, ϖ] (docs/equations.md, "General inequalities").
    """

    name = "lvi-pdnn"
    supports_inequalities = True

    def __init__(
        self,
        gamma: float = 1e5,
        network_integrator: str = "bdf2",
        network_dt: float = 2e-4,
        kin_every: int = 1,
        path_node_dt: float = 1e-4,
        tol: float = 1e-12,
        max_steps: int = 2_000_000,
    ):
        self.gamma = positive("gamma", gamma)
        self.integration = NetworkIntegration(network_integrator, network_dt, kin_every, path_node_dt)
        self.tol = positive("tol", tol)
        if int(max_steps) < 1:
            raise ConfigError(f"max_steps must be at least 1, got {max_steps}")
        self.max_steps = int(max_steps)

    def options(self) -> dict:
        """The settings that, with the name, rebuild this solver exactly."""
        return {"gamma": self.gamma, **self.integration.to_dict()}

    def perturbation(self, n_state: int) -> Perturbation | None:
        """ΔD, ΔS of (62) for a network state of n_state entries (None: the plain network (61))."""
        return None

    def integrate(
        self,
        task: Task,
        settings: SchemeSettings,
        duration: float,
        record_dt: float,
        progress: Callable[[float, float], None] | None = None,
        collision: Collision | None = None,
    ) -> dict[str, np.ndarray]:
        """Run the robot and this network together (:func:`ndso.network.integrate.integrate_network`).

        ``collision`` (avoiding): the barrier rows join the network, one multiplier per pair, and
        the perturbation of (62) is drawn for the state [x; η; μ] (N + M + P entries).
        """
        p = len(collision.model.pairs) if collision is not None and collision.avoid else 0
        pert = self.perturbation(task.system.n_joints + task.system.n_task + p)
        return integrate_network(task, settings, self.gamma, pert, self.integration, duration, record_dt, progress,
                                 collision)  # fmt: skip

    def _relax(self, qp: QP, warm_start: np.ndarray | None, tol: float, duration: float | None) -> tuple:
        """Run the network on ``qp`` by explicit Euler: (x, η, μ, steps, relative ‖e‖∞).

        ``duration`` [s] of network time (None: up to ``max_steps``, stopping at equilibrium).
        ``warm_start``: u = [x; η] (or [x; η; μ]), shorter is padded with zeros.
        """
        n, m, p = qp.n_vars, qp.n_eq, qp.n_ineq
        u = np.zeros(n + m + p)
        if warm_start is not None:
            w = np.asarray(warm_start, dtype=float)
            u[: min(len(w), n + m + p)] = w[: n + m + p]
        x, eta, mu = u[:n].copy(), u[n : n + m].copy(), np.maximum(u[n + m :], 0.0)
        dt = euler_step_size(self.gamma, qp.W, qp.C, A=qp.A)
        steps = self.max_steps if duration is None else int(np.ceil(duration / dt))
        pert = perturbation_table(self.perturbation(n + m + p))
        net = NetworkParams(qp.W, self.gamma, VARPI)
        terms = QPTerms(qp.d, qp.h, qp.lower, qp.upper)
        sp = structure(qp.W, qp.C)
        ineq = inequality_terms(qp.A, qp.b, mu) if p else None  # None: the paper's QP, compiled without rows
        steps, err = network_relax(qp.C, terms, net, sp, pert, dt, tol, steps, x, eta, ineq)
        return x, eta, mu, int(steps), err

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        x, eta, mu, steps, err = self._relax(qp, warm_start, self.tol, None)
        x_box = np.clip(x, qp.lower, qp.upper)
        kkt = qp.kkt_residual(x_box, eta, mu)
        if err <= self.tol:
            return QPSolution(x_box, eta, steps, False, kkt, mu=mu)
        infeasible = is_infeasible(qp)
        detail = f"relative |e| = {err:.2e} after {steps} steps"
        found = violations(qp, x_box) if infeasible and qp.n_ineq else ()
        if found:
            detail += "; " + ", ".join(f"{v.constraint!r} missed by {v.amount:.3g}" for v in found)
        return QPSolution(x_box, eta, steps, infeasible, kkt, SolveStatus.NOT_CONVERGED, detail, mu=mu,
                          violations=found)  # fmt: skip


class PerturbedLVIPDNNSolver(LVIPDNNSolver):
    """The perturbed network (62): u̇ = γ (I + Mᵀ + ΔD)(P_Ω(u − (Mu + q)) − u) + ΔS, seeded (64)."""

    name = "lvi-pdnn-perturbed"

    def __init__(self, seed: int = 0, gamma: float = 1e5, **integration: object):
        super().__init__(gamma, **integration)  # type: ignore[arg-type]  # checked by NetworkIntegration
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)

    def options(self) -> dict:
        """The settings that, with the name, rebuild this solver exactly."""
        return {**super().options(), "seed": self.seed}

    def perturbation(self, n_state: int) -> Perturbation:
        """ΔD, ΔS of (62) drawn from this solver's seed."""
        return Perturbation(n_state, self.seed)

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Integrate (62) over 1 ms of network time on a frozen QP and report the end state."""
        x, eta, mu, steps, _ = self._relax(qp, warm_start, 0.0, 1e-3)
        x_box = np.clip(x, qp.lower, qp.upper)
        return QPSolution(x_box, eta, steps, False, qp.kkt_residual(x_box, eta, mu), mu=mu)
