"""Exact QP solutions through qpsolvers (DAQP by default), with an infeasibility fallback.

An infeasible QP is answered lexicographically: the box ζ⁻ ≤ x ≤ ζ⁺ is kept; then the
inequalities Ax ≤ b are met as nearly as the box allows (the least ‖max(Ax − b, 0)‖₂, whose
excess s is unique); then ‖Cx − h‖₂ is minimised over the box and Ax ≤ b + s (the reachable
Cx is unique); then the QP objective among those points. The rows given up are reported as
:class:`ndso.solvers.base.Violation`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import qpsolvers
from scipy.optimize import lsq_linear

from ..exceptions import ConfigError, SolverError
from ..scheme import QP
from .base import QPSolution, Solver, SolveStatus, Violation

__all__ = ["ExactQPSolver", "least_violation", "inequality_excess", "is_infeasible", "violations", "INFEASIBLE_TOL"]

#: A QP counts as infeasible when even the best x in the box leaves ‖Cx − h‖ above
#: INFEASIBLE_TOL·(1 + ‖h‖) [m/s²], or a row of Ax ≤ b above INFEASIBLE_TOL·(1 + ‖b‖∞).
INFEASIBLE_TOL = 1e-9

#: DAQP settings for QPs with inequality rows. DAQP accepts rows violated by up to its
#: ``primal_tol`` (default 1e-6), which would let a collision row sit 1e-6 m inside its margin;
#: the least-violation problems have semi-definite Hessians, solved by proximal-point
#: iterations (``eps_prox``) run to ``eta_prox`` so that they reach the exact minimiser.
_ROWS_SETTINGS = {"primal_tol": 1e-12}
_PROX_SETTINGS = {"primal_tol": 1e-12, "eps_prox": 1e-6, "eta_prox": 1e-14}


def _daqp(problem: qpsolvers.Problem, backend: str, settings: dict | None = None):
    """Solve with ``backend`` (``settings`` apply to DAQP only; the paper's QPs keep its defaults)."""
    extra = settings if settings and backend == "daqp" else {}
    try:
        sol = qpsolvers.solve_problem(problem, solver=backend, **extra)
    except Exception as exc:  # backend errors become ours
        raise SolverError(f"{backend} failed: {type(exc).__name__}: {exc}") from exc
    if sol.x is None or not sol.found or not np.all(np.isfinite(sol.x)):
        return None
    return sol


def inequality_excess(qp: QP, backend: str = "daqp") -> np.ndarray:
    """s (P,) ≥ 0: the least ‖s‖₂ such that some x in the box has Ax ≤ b + s (zero when feasible).

    Solves min ½‖s‖² s.t. Ax − s ≤ b, s ≥ 0, ζ⁻ ≤ x ≤ ζ⁺ (s is unique, x need not be), after
    a strictly convex feasibility problem (min ½‖x‖² over the box and Ax ≤ b) has failed: when the
    rows can be met, s is exactly zero.
    """
    n, p = qp.n_vars, qp.n_ineq
    if p == 0:
        return np.zeros(0)
    problem = qpsolvers.Problem(np.eye(n), np.zeros(n), qp.A, qp.b, None, None, qp.lower, qp.upper)
    feasible = _daqp(problem, backend, _ROWS_SETTINGS)
    if feasible is not None:
        x = np.clip(feasible.x, qp.lower, qp.upper)
        if not np.any(qp.inequality_violation(x) > _ineq_tol(qp, INFEASIBLE_TOL)):
            return np.zeros(p)
    H = np.zeros((n + p, n + p))
    H[n:, n:] = np.eye(p)
    G = np.hstack([qp.A, -np.eye(p)])
    lo = np.concatenate([qp.lower, np.zeros(p)])
    hi = np.concatenate([qp.upper, np.full(p, np.inf)])
    sol = _daqp(qpsolvers.Problem(H, np.zeros(n + p), G, qp.b, None, None, lo, hi), backend, _PROX_SETTINGS)
    if sol is None:
        raise SolverError(f"{backend} could not find the least inequality violation of a QP with {p} rows")
    x = np.clip(sol.x[:n], qp.lower, qp.upper)
    return qp.inequality_violation(x)


def least_violation(qp: QP, backend: str = "daqp") -> np.ndarray:
    """argmin ‖Cx − h‖₂ over the box and Ax ≤ b.

    Without inequalities: bounded least squares (SciPy's ``lsq_linear``), joints whose box is a
    single point (collapsed bounds) fixed there. With them: a QP in x (DAQP, proximal
    iterations: CᵀC is only semi-definite); the caller relaxes b first if box ∩ {Ax ≤ b} is empty.
    """
    x = np.clip(np.zeros(qp.n_vars), qp.lower, qp.upper)
    if qp.n_ineq:
        problem = qpsolvers.Problem(qp.C.T @ qp.C, -qp.C.T @ qp.h, qp.A, qp.b, None, None, qp.lower, qp.upper)
        sol = _daqp(problem, backend, _PROX_SETTINGS)
        if sol is None:
            raise SolverError(f"{backend} could not minimise the task residual of a QP with {qp.n_ineq} inequalities")
        return np.clip(sol.x, qp.lower, qp.upper)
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


def _ineq_tol(qp: QP, tol: float) -> float:
    return tol * (1.0 + float(np.max(np.abs(qp.b), initial=0.0)))


def is_infeasible(qp: QP, tol: float = INFEASIBLE_TOL) -> bool:
    """True when no x in the box satisfies Cx = h and Ax ≤ b (to ``tol``, relative to ‖h‖ and ‖b‖∞)."""
    if qp.n_ineq:
        s = inequality_excess(qp)
        if np.any(s > _ineq_tol(qp, tol)):
            return True
        qp = replace(qp, b=qp.b + s)
    return _violates(qp, least_violation(qp), tol)


def violations(qp: QP, x: np.ndarray, tol: float = INFEASIBLE_TOL) -> tuple[Violation, ...]:
    """The inequality rows and task rows that x misses by more than ``tol`` (relative), largest first."""
    excess = qp.inequality_violation(x)
    out = [Violation(qp.labels[k], float(v)) for k, v in enumerate(excess) if v > _ineq_tol(qp, tol)]
    r = np.abs(qp.C @ x - qp.h)
    task_tol = tol * (1.0 + np.linalg.norm(qp.h))
    if qp.task_residual(x) > task_tol:
        out += [Violation(f"task row {k}", float(v)) for k, v in enumerate(r) if v > task_tol]
    return tuple(sorted(out, key=lambda v: -v.amount))


def _describe(found: tuple[Violation, ...]) -> str:
    return "could not meet " + ", ".join(f"{v.constraint!r} (by {v.amount:.3g})" for v in found)


class ExactQPSolver(Solver):
    """Solves (56)–(58), with the QP's inequalities Ax ≤ b if it has any, to solver precision.

    If the QP is infeasible, the physical limits win, then the inequalities, then the task
    (see the module docstring); the solution is flagged ``infeasible`` and names the
    constraints it could not meet (``violations``, ``detail``).
    """

    supports_inequalities = True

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

    def _solve(self, qp: QP, h: np.ndarray, b: np.ndarray):
        if not qp.n_ineq:
            return _daqp(qpsolvers.Problem(qp.W, qp.d, None, None, qp.C, h, qp.lower, qp.upper), self.backend)
        return _daqp(qpsolvers.Problem(qp.W, qp.d, qp.A, b, qp.C, h, qp.lower, qp.upper), self.backend, _ROWS_SETTINGS)

    def _meets_rows(self, qp: QP, x: np.ndarray) -> bool:
        return not np.any(qp.inequality_violation(x) > _ineq_tol(qp, self.infeasible_tol))

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        sol = self._solve(qp, qp.h, qp.b)
        infeasible = False
        relaxed = qp
        if sol is not None:
            x = np.clip(sol.x, qp.lower, qp.upper)
            if _violates(qp, x, self.infeasible_tol) or not self._meets_rows(qp, x):
                sol = None
        if sol is None:
            if qp.n_ineq:
                s = inequality_excess(qp, self.backend)
                relaxed = replace(qp, b=qp.b + s)
                infeasible = bool(np.any(s > _ineq_tol(qp, self.infeasible_tol)))
            x_ls = least_violation(relaxed, self.backend)
            infeasible = infeasible or _violates(qp, x_ls, self.infeasible_tol)
            relaxed = replace(relaxed, h=qp.C @ x_ls)
            sol = self._solve(relaxed, relaxed.h, relaxed.b)
            x = x_ls if sol is None else np.clip(sol.x, qp.lower, qp.upper)
            found = violations(qp, x, self.infeasible_tol) if infeasible and qp.n_ineq else ()
            detail = _describe(found) if found else ""
            if sol is None:
                return QPSolution(x, np.full(qp.n_eq, np.nan), 0, infeasible, float("nan"), SolveStatus.LEAST_VIOLATION,
                                  detail, mu=np.full(qp.n_ineq, np.nan), violations=found)  # fmt: skip
        else:
            found, detail = (), ""
        eta = -np.asarray(sol.y, dtype=float)  # qpsolvers: Px + q + Gᵀz + Aᵀy + z_box = 0
        mu = np.asarray(sol.z, dtype=float) if qp.n_ineq else np.zeros(0)
        used = replace(relaxed, h=qp.C @ x) if infeasible else qp  # the reachable h, the relaxed b
        kkt = used.kkt_residual(x, eta, mu if qp.n_ineq else None)
        status = SolveStatus.INFEASIBLE if infeasible else SolveStatus.SOLVED
        return QPSolution(x, eta, int(getattr(sol, "iter", 0) or 0), infeasible, kkt, status, detail, mu=mu,
                          violations=found)  # fmt: skip
