r"""A compiled exact solver for the scheme's QP with inequality rows: projected Newton on the dual.

With W = diag(w) > 0, the QP (56)–(58) with general inequalities (docs/equations.md, "General
inequalities")::

    min ½ xᵀWx + dᵀx   s.t.  Cx = h,  Ax ≤ b,  lo ≤ x ≤ hi

has the dual, in y = (η, μ) with η (M,) free and μ (P,) ≥ 0, of a concave piecewise-quadratic
function q(y) = min over the box of the Lagrangian ½xᵀWx + dᵀx − ηᵀ(Cx − h) + μᵀ(Ax − b):

    x(y) = clip(W⁻¹(Cᵀη − Aᵀμ − d), lo, hi),   ∇q = (h − Cx, Ax − b).

The rows of A couple the arms (a pair of links of two arms), so unlike
:mod:`ndso.solvers.dual_newton` the dual does not separate per arm; it is small (M + P ≤ ~20)
and solved as one. Bertsekas' projected Newton method for the bound μ ≥ 0: the multipliers
μ_i ≤ ε with ∂q/∂μ_i < 0 are held on the bound (a gradient step, projected), the rest take a
Newton step with the generalised Hessian −M_F W_F⁻¹ M_Fᵀ (M = [C; −A], F: the joints not at a
bound) plus a Levenberg term ∝ the residual, then a projected Armijo search; a projected
gradient step of length 1/L when the search fails. Its answer is a KKT point by construction
once ‖Cx − h‖∞ ≤ tol·(1 + ‖h‖∞) and ‖min(μ, b − Ax)‖∞ ≤ tol·(1 + ‖b‖∞) (x is in the box and
stationary for its box multipliers by the clip). An infeasible QP has an unbounded dual: the
iteration stops at its cap and reports it (−1); nothing it returns then is called a solution.

Measured choice (benchmarks/bench_collision.py, docs/collision.md): at the crossing-arms
steps where some of 10 rows bind it takes 2 Newton steps (3 from the last step's multipliers
alone; rarely 11–20) from the multipliers of the last two steps extrapolated in t
(:class:`ndso.collision.AvoidingController`), the whole controller step then costing a
fraction of one DAQP solve of the same QP through qpsolvers (no Python, nothing allocated).
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np
from numba import njit

from .._linalg import spd_solve_inplace
from ..scheme import QP
from .base import QPSolution, Solver

__all__ = ["DualNewtonRowsSolver", "dual_newton_rows_solve", "RowsWork", "rows_work"]


class RowsWork(NamedTuple):
    """Work arrays of :func:`dual_newton_rows_solve` for up to M + P dual variables and N joints.

    G (k, k) the Newton matrix; g, g_try, step, y_try (k,); free (k,) int64; v (N,) the
    unclipped x; M (k, N) for [C; −A].
    """

    G: np.ndarray
    g: np.ndarray
    g_try: np.ndarray
    step: np.ndarray
    y_try: np.ndarray
    free: np.ndarray
    v: np.ndarray
    M: np.ndarray


@njit(cache=True)
def rows_work(k, n):
    """A :class:`RowsWork` for k = M + P dual variables and n joints."""
    e = np.empty
    return RowsWork(e((k, k)), e(k), e(k), e(k), e(k), e(k, np.int64), e(n), e((k, n)))


@njit(cache=True)
def _x_of_y(w, d, C, A, lo, hi, y, x, v):
    """x = clip(W⁻¹(Cᵀη − Aᵀμ − d), lo, hi); v: the unclipped value."""
    m = C.shape[0]
    for j in range(x.shape[0]):
        s = -d[j]
        for a in range(m):
            s += C[a, j] * y[a]
        for r in range(A.shape[0]):
            s -= A[r, j] * y[m + r]
        s /= w[j]
        v[j] = s
        x[j] = min(max(s, lo[j]), hi[j])


@njit(cache=True)
def _eval(w, d, C, h, A, b, lo, hi, y, x, v, g):
    """x = x(y) with v its unclipped value, g = ∇q = (h − Cx, Ax − b); return q(y).

    q(y) = ½xᵀWx + dᵀx − ηᵀ(Cx − h) + μᵀ(Ax − b) = ½xᵀWx + dᵀx + yᵀg: one pass over C and A
    gives the gradient and the value (the same sums, in the same order, as computing them apart).
    """
    m = C.shape[0]
    n = x.shape[0]
    _x_of_y(w, d, C, A, lo, hi, y, x, v)
    q = 0.0
    for j in range(n):
        q += 0.5 * w[j] * x[j] * x[j] + d[j] * x[j]
    for a in range(m):
        s = h[a]
        for j in range(n):
            s -= C[a, j] * x[j]
        g[a] = s
        q += y[a] * s
    for r in range(A.shape[0]):
        s = -b[r]
        for j in range(n):
            s += A[r, j] * x[j]
        g[m + r] = s
        q += y[m + r] * s
    return q


@njit(cache=True)
def _residual(y, g, m, hn, bn):
    """max(‖h − Cx‖∞ / (1 + ‖h‖∞), ‖min(μ, b − Ax)‖∞ / (1 + ‖b‖∞)), NaN-safe (NaN → inf)."""
    r = 0.0
    for a in range(m):
        r = max(r, abs(g[a]) / hn)
    for i in range(m, y.shape[0]):
        r = max(r, abs(min(y[i], -g[i])) / bn)
    return r if r == r else np.inf


@njit(cache=True)
def dual_newton_rows_solve(w, d, C, h, A, b, lo, hi, x, y, tol, max_iter, work):
    """Solve the QP in place: x (N,) the answer, y = (η (M,), μ (P,)) the warm start, then the multipliers.

    ``work``: a :class:`RowsWork` for at least M + P dual variables. Returns the number of
    Newton iterations, or −1 if the KKT residual (module docstring) did not reach ``tol``
    within ``max_iter`` (an infeasible or degenerate QP: x and y are then not a solution).
    """
    m = C.shape[0]
    p = A.shape[0]
    k = m + p
    n = x.shape[0]
    G, g, g_try, step, y_try, free, v = work.G, work.g, work.g_try, work.step, work.y_try, work.free, work.v
    M = work.M
    for j in range(n):
        for a in range(m):
            M[a, j] = C[a, j]
        for r in range(p):
            M[m + r, j] = -A[r, j]
    hn = 0.0
    for a in range(m):
        hn = max(hn, abs(h[a]))
    hn += 1.0
    bn = 0.0
    for r in range(p):
        bn = max(bn, abs(b[r]))
    bn += 1.0
    lip = 0.0
    for j in range(n):
        c2 = 0.0
        for a in range(k):
            c2 += M[a, j] ** 2
        lip += c2 / w[j]
    lip = max(lip, 1e-300)
    for i in range(m, k):
        y[i] = max(y[i], 0.0)
    q_y = _eval(w, d, C, h, A, b, lo, hi, y, x, v, g)
    it = 0
    while True:
        res = _residual(y, g, m, hn, bn)
        if res <= tol:
            return it
        if it >= max_iter or res == np.inf:
            return -1
        it += 1
        # ε-active multipliers: on (or near) the bound with the ascent pointing out of μ ≥ 0
        eps = min(1e-3, res)
        nf = 0
        for a in range(k):
            if a >= m and y[a] <= eps and g[a] < 0.0:
                continue
            free[nf] = a
            nf += 1
        for a in range(nf):
            for c in range(nf):
                G[a, c] = 0.0
        for j in range(n):
            if lo[j] < v[j] < hi[j]:
                inv = 1.0 / w[j]
                for a in range(nf):
                    ma = M[free[a], j] * inv
                    if ma != 0.0:
                        for c in range(a + 1):
                            G[a, c] += ma * M[free[c], j]
        trace = 0.0
        for a in range(nf):
            trace += G[a, a]
            for c in range(a):
                G[c, a] = G[a, c]
        lm = 1e-12 * trace + 1e-2 * lip * min(1.0, res) ** 2 + 1e-300
        for a in range(nf):
            G[a, a] += lm
            step[a] = g[free[a]]
        solved = spd_solve_inplace(G, step, nf)
        accepted = False
        if solved:
            # the full direction: Newton on the free set, a gradient step on the held ones
            for a in range(k):
                y_try[a] = g[a] / lip  # held entries (overwritten below for the free ones)
            for a in range(nf):
                y_try[free[a]] = step[a]
            for a in range(k):
                step[a] = y_try[a]
            t = 1.0
            for _ls in range(30):
                gain = 0.0
                for a in range(k):
                    ya = y[a] + t * step[a]
                    if a >= m:
                        ya = max(ya, 0.0)
                    y_try[a] = ya
                    gain += g[a] * (ya - y[a])
                q_try = _eval(w, d, C, h, A, b, lo, hi, y_try, x, v, g_try)
                if q_try >= q_y + 1e-4 * gain and gain >= 0.0:
                    accepted = True
                    break
                # near the solution round-off hides the change of q: accept a halving of the residual
                if _residual(y_try, g_try, m, hn, bn) <= 0.5 * res:
                    accepted = True
                    break
                t *= 0.5
        if not accepted:
            for a in range(k):
                ya = y[a] + g[a] / lip
                y_try[a] = max(ya, 0.0) if a >= m else ya
            q_try = _eval(w, d, C, h, A, b, lo, hi, y_try, x, v, g_try)
        for a in range(k):
            y[a] = y_try[a]
            g[a] = g_try[a]
        q_y = q_try


class DualNewtonRowsSolver(Solver):
    """Exact solutions of QPs with inequality rows by :func:`dual_newton_rows_solve` (W diagonal).

    Falls back to the exact qpsolvers solver (``fallback``) when W is not diagonal and positive
    or the dual iteration does not settle (an infeasible QP: the fallback's INFEASIBLE answer,
    with the rows it gave up, is returned, ``fell_back`` set). Warm-starts from the multipliers
    of its previous call when the QP has the same numbers of rows.
    """

    name = "dual-newton-rows"
    supports_inequalities = True

    def __init__(self, tol: float = 1e-12, max_iter: int = 100, fallback: str = "daqp"):
        from .exact import ExactQPSolver

        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self._fallback = ExactQPSolver(fallback)
        self._y: np.ndarray | None = None

    def options(self) -> dict:
        """The settings that, with the name, rebuild this solver exactly."""
        return {"tol": self.tol, "max_iter": self.max_iter, "fallback": self._fallback.backend}

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        n, m, p = qp.n_vars, qp.n_eq, qp.n_ineq
        w = np.diag(qp.W).copy()
        if np.any(qp.W - np.diag(w)) or not np.all(w > 0) or not np.all(qp.lower <= qp.upper):
            return self._fall_back(qp)
        if self._y is None or self._y.shape[0] != m + p:
            self._y = np.zeros(m + p)
        A = np.ascontiguousarray(qp.A, dtype=float).reshape(p, n)
        x = np.empty(n)
        it = dual_newton_rows_solve(w, qp.d, qp.C, qp.h, A, qp.b, qp.lower, qp.upper, x, self._y, self.tol,
                                    self.max_iter, rows_work(m + p, n))  # fmt: skip
        if it < 0:
            self._y[:] = 0.0
            return self._fall_back(qp)
        eta, mu = self._y[:m].copy(), self._y[m:].copy()
        return QPSolution(x, eta, it, False, qp.kkt_residual(x, eta, mu if p else None), mu=mu)

    def _fall_back(self, qp: QP) -> QPSolution:
        sol = self._fallback.solve(qp)
        return replace(sol, fell_back=True, detail=(sol.detail + "; " if sol.detail else "") +
                       f"fell back to {self._fallback.name}")  # fmt: skip
