"""Exact QP solutions through qpsolvers (DAQP by default), with an infeasibility fallback."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import qpsolvers
from scipy.optimize import lsq_linear

from ..exceptions import ConfigError, SolverError
from ..scheme import QP
from .base import QPSolution, Solver, SolveStatus

__all__ = ["ExactQPSolver", "least_violation", "is_infeasible", "INFEASIBLE_TOL"]

#: A QP counts as infeasible when even the best x in the box leaves ‖Cx − h‖ above
#: INFEASIBLE_TOL·(1 + ‖h‖) [m/s²].
INFEASIBLE_TOL = 1e-9


def least_violation(qp: QP) -> np.ndarray:
    """argmin ‖Cx − h‖₂ over the box (bounded least squares, SciPy's ``lsq_linear``).

    Joints whose box is a single point (collapsed bounds) are fixed there.
    """
    x = np.clip(np.zeros(qp.n_vars), qp.lower, qp.upper)
    free = qp.upper - qp.lower > 1e-12
    if not np.any(free):
        return x
    x[~free] = qp.lower[~free]
    rhs = qp.h - qp.C[:, ~free] @ x[~free]
    res = lsq_linear(qp.C[:, free], rhs, bounds=(qp.lower[free], qp.upper[free]), method="bvls", tol=1e-12)
    x[free] = res.x
    return np.clip(x, qp.lower, qp.upper)


def _violates(qp: QP, x: np.ndarray, tol: float) -> bool:
    return bool(qp.task_residual(x) > tol * (1.0 + np.linalg.norm(qp.h)))


def is_infeasible(qp: QP, tol: float = INFEASIBLE_TOL) -> bool:
    """True when no x in the box satisfies Cx = h (to ``tol``, relative to ‖h‖)."""
    return _violates(qp, least_violation(qp), tol)


class ExactQPSolver(Solver):
    """Solves (56)–(58) to solver precision with a qpsolvers ``backend``.

    If the QP is infeasible (no x with Cx = h inside the box), the physical limits win: x is
    chosen lexicographically, first minimising ‖Cx − h‖ over the box, then the QP objective
    among those minimisers, and the solution is flagged ``infeasible``.
    """

    def __init__(self, backend: str = "daqp", infeasible_tol: float = INFEASIBLE_TOL):
        if backend not in qpsolvers.available_solvers:
            raise ConfigError(
                f"unknown qpsolvers backend {backend!r}; installed: {', '.join(sorted(qpsolvers.available_solvers))}"
            )
        self.backend = backend
        self.name = f"exact:{backend}"
        self.infeasible_tol = float(infeasible_tol)

    def options(self) -> dict:
        """The settings that, with the name, rebuild this solver exactly."""
        return {"backend": self.backend}

    def _solve(self, qp: QP, h: np.ndarray):
        problem = qpsolvers.Problem(qp.W, qp.d, None, None, qp.C, h, qp.lower, qp.upper)
        try:
            sol = qpsolvers.solve_problem(problem, solver=self.backend)
        except Exception as exc:  # backend errors become ours
            raise SolverError(f"{self.backend} failed: {type(exc).__name__}: {exc}") from exc
        if sol.x is None or not sol.found or not np.all(np.isfinite(sol.x)):
            return None
        return sol

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        sol = self._solve(qp, qp.h)
        infeasible = False
        if sol is not None:
            x = np.clip(sol.x, qp.lower, qp.upper)
            if _violates(qp, x, self.infeasible_tol):
                sol = None
        if sol is None:
            x_ls = least_violation(qp)
            infeasible = _violates(qp, x_ls, self.infeasible_tol)
            sol = self._solve(qp, qp.C @ x_ls)
            x = x_ls if sol is None else np.clip(sol.x, qp.lower, qp.upper)
            if sol is None:
                return QPSolution(x, np.full(qp.n_eq, np.nan), 0, infeasible, float("nan"), SolveStatus.LEAST_VIOLATION)
        eta = -np.asarray(sol.y, dtype=float)  # qpsolvers: Px + q + Aᵀy + z_box = 0
        h_used = qp.h if not infeasible else qp.C @ x
        kkt = replace(qp, h=h_used).kkt_residual(x, eta)
        status = SolveStatus.INFEASIBLE if infeasible else SolveStatus.SOLVED
        return QPSolution(x, eta, int(getattr(sol, "iter", 0) or 0), infeasible, kkt, status)
