"""Exact QP solutions through qpsolvers (DAQP by default), with an infeasibility fallback.

An infeasible QP is answered lexicographically: the box ζ⁻ ≤ x ≤ ζ⁺ is kept; then the
inequalities Ax ≤ b are met as nearly as the box allows (the least ‖max(Ax − b, 0)‖₂, whose
excess s is unique); then ‖Cx − h‖₂ is minimised over the box and Ax ≤ b + s (the reachable
Cx is unique); then the QP objective among those points. The rows given up are reported as
:class:`ndso.solvers.base.Violation`.

Repeated rows are merged before DAQP sees them (:func:`distinct_rows`): two collision pairs whose
closest points are the same (two links of one arm meeting at a joint, both nearest to the other
arm there) give the same row twice, and DAQP's active-set iterations cycle on such linearly
dependent rows (exit flag −2), mostly in the proximal (semi-definite) least-violation problems.
Every answer is checked and reported against the QP's own rows, and multipliers are returned
for all of them (zero for a merged copy). An instant the backend cannot answer at all is
reported, never raised: status LEAST_VIOLATION, flagged infeasible, ``detail`` says why.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .._lazy import lazy_function, lazy_module
from ..exceptions import ConfigError, SolverError
from ..scheme import QP
from .base import QPSolution, Solver, SolveStatus, Violation

if TYPE_CHECKING:
    import qpsolvers
else:
    qpsolvers = lazy_module("qpsolvers")  # with SciPy's sparse matrices: loaded by the first exact solve
lsq_linear = lazy_function("scipy.optimize", "lsq_linear")  # scipy.optimize: on the first bounded least squares

__all__ = ["ExactQPSolver", "least_violation", "inequality_excess", "is_infeasible", "violations", "distinct_rows",
           "INFEASIBLE_TOL"]  # fmt: skip

#: A QP counts as infeasible when even the best x in the box leaves ‖Cx − h‖ above
#: INFEASIBLE_TOL·(1 + ‖h‖) [m/s²], or a row of Ax ≤ b above INFEASIBLE_TOL·(1 + ‖b‖∞).
INFEASIBLE_TOL = 1e-9
#: Task residual ‖Cx − h‖ [m/s²] above which a recorded instant of a run is checked for feasibility
#: (``ndso.simulation.sampled.flag_infeasible`` and its compiled form ``ndso.network.feasibility``).
SUSPECT_RESIDUAL = 1e-6

#: DAQP settings for QPs with inequality rows. DAQP accepts rows violated by up to its
#: ``primal_tol`` (default 1e-6), which would let a collision row sit 1e-6 m inside its margin;
#: the least-violation problems have semi-definite Hessians, solved by proximal-point
#: iterations (``eps_prox``) run to ``eta_prox`` so that they reach the exact minimiser.
_ROWS_SETTINGS = {"primal_tol": 1e-12}
_PROX_SETTINGS = {"primal_tol": 1e-12, "eps_prox": 1e-6, "eta_prox": 1e-14}
#: Proximal steps tried in turn: with eps_prox = 1e-6 the outer iterations can stall short of
#: eta_prox and hit DAQP's iteration limit (exit flag −4) where a larger step converges; each
#: answer is accepted only if it meets the problem's KKT conditions (:data:`PROX_KKT_TOL`).
_PROX_STEPS = (1e-6, 1e-4, 1e-2)
#: relative KKT residual (natural residual over 1 + ‖q‖∞) a proximal answer must reach
PROX_KKT_TOL = 1e-9

#: Rows whose unit normals a/‖a‖ agree to this (∞-norm) are one constraint: the tightest is kept.
#: A merged row may then miss by up to PARALLEL_TOL·‖x‖, far below INFEASIBLE_TOL's scale.
PARALLEL_TOL = 1e-12


def distinct_rows(qp: QP) -> tuple[QP, np.ndarray]:
    """(qp with its repeated rows merged, the original index of each row kept).

    Rows a_k x ≤ b_k and a_j x ≤ b_j whose unit normals agree to :data:`PARALLEL_TOL` are one
    half-space family; only the tighter (smaller b/‖a‖) is kept, so the reduced QP has the same
    feasible set (to PARALLEL_TOL·‖x‖). A zero row with b ≥ 0 is always met and dropped; a zero
    row with b < 0 is kept (it cannot be met, and the least violation must say so). Returns
    ``qp`` itself when nothing merges.
    """
    p = qp.n_ineq
    if p == 0:
        return qp, np.arange(0)
    norms = np.linalg.norm(qp.A, axis=1)
    moving = norms > 0.0
    U = qp.A / np.where(moving, norms, 1.0)[:, None]
    near = U @ U.T > 1.0 - 1e-9  # a cheap filter: ‖u − v‖₂ < 4.5e-5 (and the diagonal)
    if np.all(moving) and np.count_nonzero(near) == p:  # the common case: nothing to merge
        return qp, np.arange(p)
    same = near & (np.max(np.abs(U[:, None, :] - U[None, :, :]), axis=2) <= PARALLEL_TOL)
    same &= moving[:, None] & moving[None, :]
    np.fill_diagonal(same, False)
    keep: list[int] = []
    for k in np.argsort(np.where(moving, qp.b / np.where(moving, norms, 1.0), qp.b), kind="stable"):
        if not moving[k]:
            if qp.b[k] < 0.0:
                keep.append(int(k))
        elif not any(same[k, i] for i in keep):
            keep.append(int(k))
    if len(keep) == p:
        return qp, np.arange(p)
    kept = np.array(sorted(keep), dtype=np.int64)
    labels = tuple(qp.labels[k] for k in kept)
    return replace(qp, A=qp.A[kept], b=qp.b[kept], labels=labels), kept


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


def _prox_solve(P: np.ndarray, q: np.ndarray, G: np.ndarray, g: np.ndarray, lo: np.ndarray,
                hi: np.ndarray, backend: str) -> np.ndarray | None:  # fmt: skip
    """argmin ½xᵀPx + qᵀx s.t. Gx ≤ g, lo ≤ x ≤ hi for a semi-definite P, checked; None if no step reaches it.

    Each proximal step of :data:`_PROX_STEPS` in turn; an answer counts only when its natural KKT
    residual max(‖x − clip(x − ∇L)‖∞, ‖min(z, g − Gx)‖∞), ∇L = Px + q + Gᵀz, is at most
    PROX_KKT_TOL·(1 + ‖q‖∞) (the box multipliers are implied by the clip).
    """
    problem = qpsolvers.Problem(P, q, G, g, None, None, lo, hi)
    tol = PROX_KKT_TOL * (1.0 + float(np.max(np.abs(q), initial=0.0)))
    for step in _PROX_STEPS:
        sol = _daqp(problem, backend, {**_PROX_SETTINGS, "eps_prox": step})
        if sol is None:
            continue
        x, z = np.clip(sol.x, lo, hi), np.asarray(sol.z, dtype=float)
        grad = P @ x + q + G.T @ z
        kkt = max(float(np.max(np.abs(x - np.clip(x - grad, lo, hi)), initial=0.0)),
                  float(np.max(np.abs(np.minimum(z, g - G @ x)), initial=0.0)))  # fmt: skip
        if kkt <= tol:
            return x
    return None


def inequality_excess(qp: QP, backend: str = "daqp") -> np.ndarray:
    """s (P,) ≥ 0: each row's excess max(a_k x − b_k, 0) at an x in the box of least total excess (zero when feasible).

    The x solves min ½‖s‖² s.t. Ax − s ≤ b, s ≥ 0, ζ⁻ ≤ x ≤ ζ⁺ on the *distinct* rows (repeated
    rows merged by :func:`distinct_rows`, so a row given twice does not weigh twice; s is unique
    there, x need not be), after a strictly convex feasibility problem (min ½‖x‖² over the box
    and Ax ≤ b) has failed: when the rows can be met, s is exactly zero. A merged copy of a row
    reports its own excess at that x. Raises SolverError when no
    proximal step reaches the minimiser.
    """
    if qp.n_ineq == 0:
        return np.zeros(0)
    return qp.inequality_violation(_rows_point(qp, backend))


def _rows_point(qp: QP, backend: str) -> np.ndarray:
    """An x in the box with the least ‖max(Ax − b, 0)‖₂ (see :func:`inequality_excess`)."""
    full = qp
    qp, _ = distinct_rows(qp)
    n, p = qp.n_vars, qp.n_ineq
    if p == 0:
        return np.clip(np.zeros(n), qp.lower, qp.upper)
    problem = qpsolvers.Problem(np.eye(n), np.zeros(n), qp.A, qp.b, None, None, qp.lower, qp.upper)
    feasible = _daqp(problem, backend, _ROWS_SETTINGS)
    if feasible is not None:
        x = np.clip(feasible.x, qp.lower, qp.upper)
        if not np.any(full.inequality_violation(x) > _ineq_tol(full, INFEASIBLE_TOL)):
            return x
    H = np.zeros((n + p, n + p))
    H[n:, n:] = np.eye(p)
    G = np.hstack([qp.A, -np.eye(p)])
    lo = np.concatenate([qp.lower, np.zeros(p)])
    hi = np.concatenate([qp.upper, np.full(p, np.inf)])
    xs = _prox_solve(H, np.zeros(n + p), G, qp.b, lo, hi, backend)
    if xs is not None:
        return xs[:n]
    raise SolverError(f"{backend} could not find the least inequality violation of a QP with {p} rows")


def least_violation(qp: QP, backend: str = "daqp") -> np.ndarray:
    """argmin ‖Cx − h‖₂ over the box and Ax ≤ b.

    Without inequalities: bounded least squares (SciPy's ``lsq_linear``), joints whose box is a
    single point (collapsed bounds) fixed there. With them: a QP in x (DAQP, proximal
    iterations checked by their KKT residual, :func:`_prox_solve`: CᵀC is only semi-definite;
    repeated rows merged, :func:`distinct_rows`); the caller relaxes b first if box ∩ {Ax ≤ b} is
    empty. Raises SolverError if no proximal step reaches the minimiser.
    """
    x = np.clip(np.zeros(qp.n_vars), qp.lower, qp.upper)
    if qp.n_ineq:
        rows, _ = distinct_rows(qp)
        x_ls = _prox_solve(qp.C.T @ qp.C, -qp.C.T @ qp.h, rows.A, rows.b, qp.lower, qp.upper, backend)
        if x_ls is not None:
            return x_ls
        raise SolverError(f"{backend} could not minimise the task residual of a QP with {qp.n_ineq} inequalities")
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
    """True when no x in the box satisfies Cx = h and Ax ≤ b (to ``tol``, relative to ‖h‖ and ‖b‖∞).

    A QP with rows that the backend cannot decide (no least-violation point found) counts as
    infeasible, as :meth:`ExactQPSolver.solve` reports it: never as a success.
    """
    try:
        if qp.n_ineq:
            s = inequality_excess(qp)
            if np.any(s > _ineq_tol(qp, tol)):
                return True
            qp = replace(qp, b=qp.b + s)
        return _violates(qp, least_violation(qp), tol)
    except SolverError:
        if not qp.n_ineq:
            raise
        return True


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
        return {"backend": self.backend, "infeasible_tol": self.infeasible_tol}

    def _solve(self, qp: QP, h: np.ndarray, b: np.ndarray):
        if not qp.n_ineq:
            return _daqp(qpsolvers.Problem(qp.W, qp.d, None, None, qp.C, h, qp.lower, qp.upper), self.backend)
        return _daqp(qpsolvers.Problem(qp.W, qp.d, qp.A, b, qp.C, h, qp.lower, qp.upper), self.backend, _ROWS_SETTINGS)

    def _refine(self, relaxed: QP):
        """The QP's own solution among the least-violation points: ``relaxed`` has the relaxed b, the reachable h.

        Its feasible set is not empty (the least-violation point is in it) but degenerate: Cx = h
        and the active rows and bounds there are linearly dependent, so DAQP at primal_tol 1e-12
        can call it infeasible (exit flag −1). Then DAQP's default tolerance is tried, and its
        answer kept only if it meets Cx = h and the rows to :data:`INFEASIBLE_TOL` (else None).
        """
        sol = self._solve(relaxed, relaxed.h, relaxed.b)
        if sol is not None or not relaxed.n_ineq:
            return sol
        problem = qpsolvers.Problem(relaxed.W, relaxed.d, relaxed.A, relaxed.b, relaxed.C, relaxed.h, relaxed.lower,
                                    relaxed.upper)  # fmt: skip
        sol = _daqp(problem, self.backend, {})
        if sol is None:
            return None
        x = np.clip(sol.x, relaxed.lower, relaxed.upper)
        return None if _violates(relaxed, x, self.infeasible_tol) or not self._meets_rows(relaxed, x) else sol

    def _meets_rows(self, qp: QP, x: np.ndarray) -> bool:
        return not np.any(qp.inequality_violation(x) > _ineq_tol(qp, self.infeasible_tol))

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        red, kept = distinct_rows(qp)
        try:
            sol = self._solve(red, red.h, red.b)
        except SolverError:  # the backend gave up: the lexicographic answer below, reported, not raised
            sol = None
        if sol is not None:
            x = np.clip(sol.x, qp.lower, qp.upper)
            if not _violates(qp, x, self.infeasible_tol) and self._meets_rows(qp, x):
                return self._answer(qp, qp, kept, x, sol, False, ())
        # infeasible, or the backend could not solve it: the lexicographic answer
        x_rows = None
        try:
            relaxed, s_full = red, np.zeros(qp.n_ineq)
            if red.n_ineq:
                x_rows = _rows_point(red, self.backend)
                s_full = qp.inequality_violation(x_rows)
                relaxed = replace(red, b=red.b + s_full[kept])
            x_ls = least_violation(relaxed, self.backend)
        except SolverError as exc:  # reported, not raised: the box and (as far as found) the rows kept
            x = np.clip(np.zeros(qp.n_vars), qp.lower, qp.upper) if x_rows is None else x_rows
            found = violations(qp, x, self.infeasible_tol)
            detail = f"{exc}; the answer keeps the limits" + ("" if x_rows is None else " and the rows it could")
            return QPSolution(x, np.full(qp.n_eq, np.nan), 0, True, float("nan"), SolveStatus.LEAST_VIOLATION,
                              detail + (f"; {_describe(found)}" if found else ""), mu=np.full(qp.n_ineq, np.nan),
                              violations=found)  # fmt: skip
        tol = self.infeasible_tol
        infeasible = bool(np.any(s_full > _ineq_tol(qp, tol))) or _violates(qp, x_ls, tol)
        relaxed = replace(relaxed, h=qp.C @ x_ls)
        try:
            sol = self._refine(relaxed)
        except SolverError:  # the least-violation point stands
            sol = None
        x = x_ls if sol is None else np.clip(sol.x, qp.lower, qp.upper)
        found = violations(qp, x, self.infeasible_tol) if infeasible and qp.n_ineq else ()
        if sol is None:
            return QPSolution(x, np.full(qp.n_eq, np.nan), 0, infeasible, float("nan"), SolveStatus.LEAST_VIOLATION,
                              _describe(found) if found else "", mu=np.full(qp.n_ineq, np.nan),
                              violations=found)  # fmt: skip
        used = replace(qp, b=qp.b + s_full, h=qp.C @ x) if infeasible else qp  # the relaxed b, the reachable h
        return self._answer(qp, used, kept, x, sol, infeasible, found)

    def _answer(self, qp: QP, used: QP, kept: np.ndarray, x: np.ndarray, sol, infeasible: bool,
                found: tuple[Violation, ...]) -> QPSolution:  # fmt: skip
        """The solution of ``qp`` from the backend's answer ``sol`` to its reduced form (rows ``kept``).

        ``used``: the QP x solves (``qp``, or its relaxed form when infeasible), whose KKT residual is
        reported; a merged copy of a row gets multiplier 0 (its kept twin carries the multiplier).
        """
        eta = -np.asarray(sol.y, dtype=float)  # qpsolvers: Px + q + Gᵀz + Aᵀy + z_box = 0
        mu = np.zeros(qp.n_ineq)
        if qp.n_ineq:
            mu[kept] = np.asarray(sol.z, dtype=float)
        kkt = used.kkt_residual(x, eta, mu if qp.n_ineq else None)
        status = SolveStatus.INFEASIBLE if infeasible else SolveStatus.SOLVED
        return QPSolution(x, eta, int(getattr(sol, "iter", 0) or 0), infeasible, kkt, status,
                          _describe(found) if found else "", mu=mu, violations=found)  # fmt: skip
