"""A compiled exact solver for the scheme's QP when W is diagonal: semismooth Newton on the dual.

With W = diag(w) > 0, a box and C block-diagonal (one block of m_k rows per arm), the QP (56)–(58)
separates into one small QP per arm::

    min ½ Σ w_i x_i² + d_i x_i   s.t.  C_k x_k = h_k,  lo ≤ x ≤ hi.

Its dual in the multipliers η_k (m_k per arm) is concave and smooth:
x(η) = clip(W⁻¹(Cᵀη − d), lo, hi), ∇q(η) = h − C x(η). Newton steps with the generalised
Hessian −C_F W_F⁻¹ C_Fᵀ (F: the joints not at a bound), a small Levenberg term and an Armijo
line search converge to ∇q = 0, i.e. C x = h with x in the box — the QP's KKT point. Warm-started
from the previous η this takes one or two iterations per control step. If ∇q does not vanish
(the QP is infeasible), the iteration stops at its cap and the caller falls back.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numba import njit

from .._linalg import spd_solve_inplace
from ..scheme import QP
from .base import QPSolution, Solver

__all__ = [
    "DualNewtonSolver",
    "dual_newton_solve",
    "dual_newton_solve6",
    "dual_newton_solve6_into",
    "dual_newton_solve_into",
    "dual_newton_solve_rows",
]


@njit(cache=True, inline="always")
def _trial(w, d, C, h, lo, hi, s, e, rows, mk, y, x, c):
    """x = clip(W⁻¹(Cᵀy − d), lo, hi) on joints s:e, c = C x on the block's rows; returns the dual value q(y).

    One pass over the joints: the same sums, in the same order, as computing x, then C x, then
    q = ½ xᵀW x + dᵀx − yᵀ(C x − h) apart (bit-identical results).
    """
    for a in range(mk):
        c[a] = 0.0
    q = 0.0
    for j in range(s, e):
        v = 0.0
        for a in range(mk):
            v += C[rows + a, j] * y[a]
        v = (v - d[j]) / w[j]
        xj = min(max(v, lo[j]), hi[j])
        x[j] = xj
        q += 0.5 * w[j] * xj * xj + d[j] * xj
        for a in range(mk):
            c[a] += C[rows + a, j] * xj
    for a in range(mk):
        q -= y[a] * (c[a] - h[rows + a])
    return q


@njit(cache=True, inline="always")
def _block(w, d, C, h, lo, hi, s, e, rows, mk, x, eta, tol, max_iter, work):
    """Dual Newton on one block (joints s:e, rows rows:rows+mk); returns its iterations, −1 at the cap.

    work (mk + 6, mk): scratch (the Newton matrix, then g, the step, y, y_try, C x, C x at y_try).
    Each trial point's x, C x and q come from one :func:`_trial` pass, reused by the next
    iteration's residual and Armijo test (the iterates are those of the textbook loop that
    recomputes them).
    """
    G = work[:mk]
    g, step, y, y_try, c, c_try = work[mk], work[mk + 1], work[mk + 2], work[mk + 3], work[mk + 4], work[mk + 5]
    hn = 0.0
    for a in range(mk):
        hn = max(hn, abs(h[rows + a]))
    hn = 1.0 + hn
    lip = 0.0
    for j in range(s, e):
        c2 = 0.0
        for a in range(mk):
            c2 += C[rows + a, j] ** 2
        lip += c2 / w[j]
    lip = max(lip, 1e-300)
    for a in range(mk):
        y[a] = eta[rows + a]
    q = _trial(w, d, C, h, lo, hi, s, e, rows, mk, y, x, c)
    ok = False
    it = 0
    while it < max_iter:
        gmax = 0.0
        for a in range(mk):
            g[a] = h[rows + a] - c[a]
            gmax = max(gmax, abs(g[a]))
        if gmax <= tol * hn:
            ok = True
            break
        it += 1
        # generalised Hessian on the free set (lo < x < hi: exactly where x(y) is not clipped), plus a
        # Levenberg term
        for a in range(mk):
            for b in range(mk):
                G[a, b] = 0.0
        for j in range(s, e):
            if lo[j] < x[j] < hi[j]:
                inv = 1.0 / w[j]
                for a in range(mk):
                    for b in range(mk):
                        G[a, b] += C[rows + a, j] * C[rows + b, j] * inv
        trace = 0.0
        for a in range(mk):
            trace += G[a, a]
        # Levenberg–Marquardt term ∝ the residual: bounded steps when the free set is
        # rank-deficient, full Newton (quadratic convergence) as the residual vanishes
        mu = 1e-12 * trace + 1e-2 * lip * min(1.0, gmax / hn) ** 2 + 1e-300
        for a in range(mk):
            G[a, a] += mu
            step[a] = g[a]
        solved = spd_solve_inplace(G, step, mk)
        # Armijo line search on the concave dual
        accepted = False
        q_try = q
        if solved:
            slope = 0.0
            for a in range(mk):
                slope += g[a] * step[a]
            t = 1.0
            for _ls in range(30):
                for a in range(mk):
                    y_try[a] = y[a] + t * step[a]
                q_try = _trial(w, d, C, h, lo, hi, s, e, rows, mk, y_try, x, c_try)
                # Armijo on the dual, or (near the solution, where round-off hides the change
                # of q) a halving of the residual ‖h − Cx‖∞
                if q_try >= q + 1e-4 * t * slope:
                    accepted = True
                    break
                gnew = 0.0
                for a in range(mk):
                    gnew = max(gnew, abs(h[rows + a] - c_try[a]))
                if gnew <= 0.5 * gmax:
                    accepted = True
                    break
                t *= 0.5
        if not accepted:
            # a kink or a rank-deficient free set stalled Newton: take a gradient step of
            # length 1/L (L ≥ λ_max(C W⁻¹ Cᵀ) bounds the Lipschitz constant of ∇q): it always ascends
            for a in range(mk):
                y_try[a] = y[a] + g[a] / lip
            q_try = _trial(w, d, C, h, lo, hi, s, e, rows, mk, y_try, x, c_try)
        for a in range(mk):
            y[a] = y_try[a]
            c[a] = c_try[a]
        q = q_try
    for a in range(mk):
        eta[rows + a] = y[a]
    return it if ok else -1


# _nrt=True stated on the kernels that allocate their scratch: a caller compiled without Numba's
# reference counting (the controller step) would otherwise pass that flag on, and they could not allocate
@njit(cache=True, _nrt=True)
def dual_newton_solve(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter):
    """:func:`dual_newton_solve_rows` with 3 task rows per arm (position tasks), its loops unrolled."""
    return dual_newton_solve_into(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter, np.empty((9, 3)))


@njit(cache=True)
def dual_newton_solve_into(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter, work):
    """:func:`dual_newton_solve` with the caller's scratch ``work`` (9, 3) (no allocation, for the controller)."""
    worst = 0
    for k in range(starts.shape[0] - 1):
        it = _block(w, d, C, h, lo, hi, starts[k], starts[k + 1], 3 * k, 3, x, eta, tol, max_iter, work)
        if it < 0:
            return -1
        worst = max(worst, it)
    return worst


@njit(cache=True, _nrt=True)
def dual_newton_solve6(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter):
    """:func:`dual_newton_solve_rows` with 6 task rows per arm (pose tasks), its loops unrolled."""
    return dual_newton_solve6_into(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter, np.empty((12, 6)))


@njit(cache=True)
def dual_newton_solve6_into(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter, work):
    """:func:`dual_newton_solve6` with the caller's scratch ``work`` (12, 6) (no allocation, for the controller)."""
    worst = 0
    for k in range(starts.shape[0] - 1):
        it = _block(w, d, C, h, lo, hi, starts[k], starts[k + 1], 6 * k, 6, x, eta, tol, max_iter, work)
        if it < 0:
            return -1
        worst = max(worst, it)
    return worst


@njit(cache=True, _nrt=True)
def dual_newton_solve_rows(w, d, C, h, lo, hi, starts, tstarts, x, eta, tol, max_iter):
    """Solve the separable QP in place (``eta`` is the warm start, then the multipliers).

    Arm k owns variables starts[k]:starts[k+1] and rows tstarts[k]:tstarts[k+1] of C (None: 3
    rows per arm); its m_k × m_k Newton system is solved by a small Cholesky.
    Returns the largest iteration count over the arms, or −1 if some arm did not reach
    ‖C_k x_k − h_k‖∞ ≤ tol·(1 + ‖h_k‖∞) within ``max_iter`` (infeasible or degenerate QP).
    """
    if tstarts is None:
        return dual_newton_solve(w, d, C, h, lo, hi, starts, x, eta, tol, max_iter)
    K = starts.shape[0] - 1
    mmax = 3
    for k in range(K):
        mmax = max(mmax, tstarts[k + 1] - tstarts[k])
    work = np.empty((mmax + 6, mmax))
    worst = 0
    for k in range(K):
        rows = tstarts[k]
        mk = tstarts[k + 1] - rows
        it = _block(w, d, C, h, lo, hi, starts[k], starts[k + 1], rows, mk, x, eta, tol, max_iter, work)
        if it < 0:
            return -1
        worst = max(worst, it)
    return worst


class DualNewtonSolver(Solver):
    """Exact solutions of the scheme's QP by :func:`dual_newton_solve` (W diagonal, C block-diagonal).

    ``starts`` gives the arms' first joint indices; by default the QP's own ``blocks`` are used
    (the scheme's QPs carry them), and a QP without them goes to the fallback.
    Falls back to the exact qpsolvers solver (``fallback``) when the QP is not of that form or
    the dual iteration does not settle (infeasible QP); ``status`` says which path answered.
    Warm-starts from the multipliers of its previous call.
    """

    name = "dual-newton"

    def __init__(self, starts: object | None = None, tol: float = 1e-12, max_iter: int = 60, fallback: str = "daqp"):
        from .exact import ExactQPSolver

        self.starts = None if starts is None else np.asarray(starts, dtype=np.int64)
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self._fallback = ExactQPSolver(fallback)
        self._eta: np.ndarray | None = None

    def options(self) -> dict:
        """The settings that, with the name, rebuild this solver exactly."""
        return {"tol": self.tol, "max_iter": self.max_iter, "fallback": self._fallback.backend}

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        n, m = qp.n_vars, qp.n_eq
        blocks = self.starts if self.starts is not None else qp.blocks
        w = np.diag(qp.W).copy()
        starts = None if blocks is None else np.asarray(blocks, dtype=np.int64)
        if starts is not None and qp.task_blocks is not None and self.starts is None:
            tstarts = np.asarray(qp.task_blocks, dtype=np.int64)
        elif starts is not None and m == 3 * (len(starts) - 1):
            tstarts = 3 * np.arange(len(starts), dtype=np.int64)
        else:
            tstarts = None
        separable = (
            tstarts is not None and starts is not None and starts[-1] == n and tstarts[-1] == m
            and not np.any(qp.W - np.diag(w)) and np.all(w > 0) and np.all(qp.lower <= qp.upper)
        )  # fmt: skip
        if not separable:
            return self._fall_back(qp)
        if self._eta is None or self._eta.shape[0] != m:
            self._eta = np.zeros(m)
        x = np.empty(n)
        it = dual_newton_solve_rows(w, qp.d, qp.C, qp.h, qp.lower, qp.upper, starts, tstarts, x, self._eta, self.tol,
                                    self.max_iter)  # fmt: skip
        if it < 0:
            self._eta[:] = 0.0
            return self._fall_back(qp)
        return QPSolution(x, self._eta.copy(), it, False, qp.kkt_residual(x, self._eta))

    def _fall_back(self, qp: QP) -> QPSolution:
        sol = self._fallback.solve(qp)
        return replace(sol, fell_back=True, detail=f"fell back to {self._fallback.name}")
