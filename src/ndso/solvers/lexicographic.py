"""A compiled least-violation solve of the scheme's QP: the exact solver's answer when Cx = h is out of reach.

With W = diag(w) > 0 and C block-diagonal (one block of rows per arm: 3 for a position task,
6 for a pose task; or per group of arms a relative task couples), each block's QP (56)–(58)::

    min ½ Σ w_j x_j² + d_j x_j   s.t.  C_k x_k = h_k,  lo ≤ x ≤ hi

may be infeasible: no x in the box reaches h_k. :class:`ndso.solvers.exact.ExactQPSolver` then
answers lexicographically (the physical limits win), and so does :func:`least_violation_blocks`:

1. r* = C_k x over the box closest to h_k, min ‖C_k x − h_k‖₂ (bounded least squares,
   :func:`ndso.solvers.exact.least_violation`); r* is unique, the x reaching it need not be;
2. among the x in the box with C_k x = r*, the one of least objective (unique: W > 0).

Both stages are primal active-set methods on one block's joints, each a finite sequence of exact
steps on the free joints (the others held at a bound): stage 1 the least-norm step to the least
squares point of the free columns, stage 2 the equality-constrained Newton step that keeps
C_k x = r*. The m_k × m_k systems are solved through their eigen-decomposition (Jacobi), so a
rank-deficient free set (fewer independent columns than rows once the task is out of reach, a
joint that does not move the tip) needs no special case. A feasible QP gives r* = h_k, and stage 2
is then the QP itself: the kernel also answers the feasible but degenerate QPs on which the dual
Newton iteration (:mod:`ndso.solvers.dual_newton`) stalls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..exceptions import ShapeError
from ..scheme import QP

__all__ = ["least_violation_solve", "least_violation_blocks", "solve_least_violation"]

#: relative size below which an eigenvalue of the free set's m_k × m_k Gram matrix counts as zero
_RANK_TOL = 1e-13


@njit(cache=True)
def _pinv_solve(M, r, y, A, V):
    """y = M⁺ r for a symmetric positive semidefinite k × k M (cyclic Jacobi; A, V: k × k scratch)."""
    k = r.shape[0]
    for a in range(k):
        for b in range(k):
            A[a, b] = M[a, b]
            V[a, b] = 1.0 if a == b else 0.0
    for _sweep in range(30):
        off = 0.0
        diag = 0.0
        for a in range(k):
            diag += A[a, a] ** 2
            for b in range(a + 1, k):
                off += A[a, b] ** 2
        if off <= 1e-32 * diag or off == 0.0:
            break
        for p in range(k - 1):
            for q in range(p + 1, k):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                A[p, p] -= t * apq
                A[q, q] += t * apq
                A[p, q] = 0.0
                A[q, p] = 0.0
                for i in range(k):
                    if i != p and i != q:
                        aip = A[i, p]
                        aiq = A[i, q]
                        A[i, p] = c * aip - s * aiq
                        A[p, i] = A[i, p]
                        A[i, q] = s * aip + c * aiq
                        A[q, i] = A[i, q]
                for i in range(k):
                    vip = V[i, p]
                    viq = V[i, q]
                    V[i, p] = c * vip - s * viq
                    V[i, q] = s * vip + c * viq
    lmax = A[0, 0]
    for a in range(1, k):
        lmax = max(lmax, A[a, a])
    for a in range(k):
        y[a] = 0.0
    if lmax <= 0.0:
        return
    for i in range(k):
        lam = A[i, i]
        if lam > _RANK_TOL * lmax:
            coef = 0.0
            for a in range(k):
                coef += V[a, i] * r[a]
            coef /= lam
            for a in range(k):
                y[a] += coef * V[a, i]


@njit(cache=True)
def _ratio_step(lo, hi, s, e, state, x, p):
    """x += α p on the free joints, α ≤ 1 the longest step inside the box; the blocking joint joins its bound.

    Returns (α, the blocking joint or −1).
    """
    alpha = 1.0
    blk = -1
    side = 0
    for j in range(s, e):
        if state[j] != 0:
            continue
        if p[j] < 0.0 and x[j] + alpha * p[j] < lo[j]:
            alpha = max((lo[j] - x[j]) / p[j], 0.0)
            blk, side = j, -1
        elif p[j] > 0.0 and x[j] + alpha * p[j] > hi[j]:
            alpha = max((hi[j] - x[j]) / p[j], 0.0)
            blk, side = j, 1
    for j in range(s, e):
        if state[j] == 0:
            x[j] = min(max(x[j] + alpha * p[j], lo[j]), hi[j])
    if blk >= 0:
        x[blk] = lo[blk] if side < 0 else hi[blk]
        state[blk] = side
    return alpha, blk


@njit(cache=True)
def _residual(C, h, s, e, x, nu):
    """nu = h − C x on the block's rows; returns ‖nu‖∞."""
    worst = 0.0
    for a in range(C.shape[0]):
        cx = 0.0
        for j in range(s, e):
            cx += C[a, j] * x[j]
        nu[a] = h[a] - cx
        worst = max(worst, abs(nu[a]))
    return worst


@njit(cache=True)
def _largest_column(C, s, e):
    """max_j ‖C[:, j]‖₂ over the block's columns (the scale of "this column does not move the tip")."""
    cmax = 0.0
    for j in range(s, e):
        cmax = max(cmax, np.sqrt(_col_dot(C, j, C[:, j])))
    return cmax


@njit(cache=True)
def _col_dot(C, j, v):
    """Σ_a C[a, j] v[a] over the block's rows (in row order)."""
    acc = C[0, j] * v[0]
    for a in range(1, C.shape[0]):
        acc += C[a, j] * v[a]
    return acc


@njit(cache=True)
def _inf_norm1(h):
    """1 + ‖h‖∞: the scale of the block's right-hand side."""
    hmax = 0.0
    for a in range(h.shape[0]):
        hmax = max(hmax, abs(h[a]))
    return 1.0 + hmax


@njit(cache=True)
def _stage1(C, h, lo, hi, s, e, x, state, p, work, max_iter):
    """Stage 1 on one block (C, h: its k rows): x in the box with C x closest to h. Returns iterations, −1 at the cap.

    state: per joint 0 free, ±1 at lo/hi, 2 fixed; p (n): the step; work (3k + 2, k): M, A, V (k × k each), ν, y.
    """
    k = C.shape[0]
    M, A, V = work[0:k], work[k : 2 * k], work[2 * k : 3 * k]
    nu, y = work[3 * k], work[3 * k + 1]
    hn = _inf_norm1(h)
    cmax = _largest_column(C, s, e)
    released = -1
    for it in range(max_iter):
        _residual(C, h, s, e, x, nu)
        for a in range(k):
            for b in range(k):
                M[a, b] = 0.0
        nfree = 0
        for j in range(s, e):
            if state[j] == 0:
                nfree += 1
                for a in range(k):
                    for b in range(k):
                        M[a, b] += C[a, j] * C[b, j]
        pmax = 0.0
        if nfree:
            _pinv_solve(M, nu, y, A, V)  # the least-norm step to the free columns' least-squares point
            for j in range(s, e):
                p[j] = _col_dot(C, j, y) if state[j] == 0 else 0.0
                pmax = max(pmax, abs(p[j]))
        if pmax > 0.0:
            alpha, blk = _ratio_step(lo, hi, s, e, state, x, p)
            if blk >= 0:
                if blk == released and alpha == 0.0:
                    state[blk] = 2  # released and blocked at once (round-off): it stays, no cycling
                released = -1
                continue
            _residual(C, h, s, e, x, nu)
        # stationary on the free joints: release the bound joint whose move reduces ‖Cx − h‖ most
        best = 0.0
        jb = -1
        for j in range(s, e):
            st = state[j]
            if st == -1 or st == 1:
                g = _col_dot(C, j, nu)  # −∂½‖Cx − h‖²/∂x_j
                viol = g if st == -1 else -g
                if viol > 1e-13 * cmax * hn and viol > best:
                    best, jb = viol, j
        if jb < 0:
            return it
        state[jb] = 0
        released = jb
    return -1


@njit(cache=True)
def _stage2(w, d, C, lo, hi, s, e, x, state, p, work, lam, max_iter):
    """Stage 2 on one block: least objective keeping C x fixed, from the stage-1 point; iterations, −1 at the cap.

    lam (k): the multipliers of C x = r* on return (the LVI sign convention, Wx + d − Cᵀη + box terms = 0).
    """
    k = C.shape[0]
    M, A, V = work[0:k], work[k : 2 * k], work[2 * k : 3 * k]
    rhs = work[3 * k]
    released = -1
    for it in range(max_iter):
        for a in range(k):
            rhs[a] = 0.0
            for b in range(k):
                M[a, b] = 0.0
        for j in range(s, e):
            if state[j] == 0:
                g = w[j] * x[j] + d[j]
                for a in range(k):
                    rhs[a] += C[a, j] * g / w[j]
                    for b in range(k):
                        M[a, b] += C[a, j] * C[b, j] / w[j]
        _pinv_solve(M, rhs, lam, A, V)
        pmax = 0.0
        scale = 0.0
        for j in range(s, e):
            if state[j] == 0:
                p[j] = -(w[j] * x[j] + d[j] - _col_dot(C, j, lam)) / w[j]
                pmax = max(pmax, abs(p[j]))
                scale = max(scale, abs(x[j]))
            else:
                p[j] = 0.0
        if pmax > 1e-15 * (1.0 + scale):
            alpha, blk = _ratio_step(lo, hi, s, e, state, x, p)
            if blk >= 0:
                if blk == released and alpha == 0.0:
                    state[blk] = 2  # released and blocked at once (a joint the violation holds): it stays
                released = -1
                continue
        # the free joints are optimal: release the bound joint whose multiplier has the wrong sign
        best = 0.0
        jb = -1
        for j in range(s, e):
            st = state[j]
            if st == -1 or st == 1:
                ctl = _col_dot(C, j, lam)
                mu = w[j] * x[j] + d[j] - ctl  # ∂/∂x_j of the Lagrangian
                viol = -mu if st == -1 else mu
                if viol > 1e-12 * (1.0 + abs(d[j]) + abs(w[j] * x[j]) + abs(ctl)) and viol > best:
                    best, jb = viol, j
        if jb < 0:
            return it
        state[jb] = 0
        released = jb
    return -1


@njit(cache=True)
def least_violation_solve(w, d, C, h, lo, hi, starts, x, eta, max_iter):
    """:func:`least_violation_blocks` for 3-row blocks (position tasks): block k is rows 3k:3k+3."""
    return least_violation_blocks(w, d, C, h, lo, hi, starts, 3 * np.arange(starts.shape[0]), x, eta, max_iter)


@njit(cache=True)
def least_violation_blocks(w, d, C, h, lo, hi, starts, tstarts, x, eta, max_iter):
    """The lexicographic answer of the separable QP, block by block, in place (see the module docstring).

    w, d, lo, hi, x (n); C (M, n) block-diagonal: block k is rows ``tstarts[k]:tstarts[k+1]``
    (3 for a position task, 6 for a pose task, more for arms coupled by a relative task) and
    columns ``starts[k]:starts[k+1]``; h, eta (M). ``x`` is the starting point on entry (any
    values; clipped into the box) and the answer on return; ``eta`` receives the multipliers of
    C_k x = r*_k. Joints whose box is a point (hi − lo ≤ 1e-12) stay at min(lo, hi), as in
    :func:`ndso.solvers.exact.least_violation`. Returns the total number of active-set
    iterations, or −1 if a block reached ``max_iter`` iterations in a stage (a degenerate QP; x
    is then in the box but not the answer).
    """
    n = x.shape[0]
    K = starts.shape[0] - 1
    state = np.zeros(n, np.int64)  # 0 free, −1 at lo, +1 at hi, 2 fixed (a point box, or pinned by stage 1)
    p = np.zeros(n)
    kmax = 1
    for k in range(K):
        kmax = max(kmax, tstarts[k + 1] - tstarts[k])
    buf = np.empty((3 * kmax + 2) * kmax)
    lam_buf = np.empty(kmax)
    total = 0
    for k in range(K):
        s = starts[k]
        e = starts[k + 1]
        r0, r1 = tstarts[k], tstarts[k + 1]
        rk = r1 - r0
        if rk == 0:  # no task rows on these joints: the box-constrained minimiser of ½ w x² + d x
            for j in range(s, e):
                x[j] = min(lo[j], hi[j]) if hi[j] - lo[j] <= 1e-12 else min(max(-d[j] / w[j], lo[j]), hi[j])
            continue
        work = buf[: (3 * rk + 2) * rk].reshape((3 * rk + 2, rk))
        lam = lam_buf[:rk]
        Ck = C[r0:r1]
        hk = h[r0:r1]
        for j in range(s, e):
            if hi[j] - lo[j] <= 1e-12:
                x[j] = min(lo[j], hi[j])
                state[j] = 2
            elif not x[j] > lo[j]:  # also a NaN start
                x[j] = lo[j]
                state[j] = -1
            elif x[j] >= hi[j]:
                x[j] = hi[j]
                state[j] = 1
            else:
                state[j] = 0
        it1 = _stage1(Ck, hk, lo, hi, s, e, x, state, p, work, max_iter)
        if it1 < 0:
            return -1
        # joints held at a bound by the violation itself (C_jᵀν ≠ 0) stay there: every point reaching r* has them so
        nu = work[3 * rk]
        if _residual(Ck, hk, s, e, x, nu) > 1e-12 * _inf_norm1(hk):
            # (a clear margin above round-off: a joint left unpinned is still held by stage 2's C x = r*)
            nn = 0.0
            for a in range(rk):
                nn += nu[a] ** 2
            pin = 1e-10 * _largest_column(Ck, s, e) * np.sqrt(nn)
            for j in range(s, e):
                g = _col_dot(Ck, j, nu)
                if (state[j] == -1 or state[j] == 1) and abs(g) > pin:
                    state[j] = 2
        it2 = _stage2(w, d, Ck, lo, hi, s, e, x, state, p, work, lam, max_iter)
        if it2 < 0:
            return -1
        for a in range(rk):
            eta[r0 + a] = lam[a]
        total += it1 + it2
    return total


def solve_least_violation(qp: QP, max_iter: int = 100) -> tuple[np.ndarray, np.ndarray, int]:
    """(x, η, iterations) of :func:`least_violation_blocks` for a scheme QP with ``blocks`` and a diagonal W.

    Iterations are −1 when the kernel stopped at its cap (x is then not the answer).
    """
    w = np.diag(qp.W).copy()
    if qp.blocks is None or np.any(qp.W - np.diag(w)) or not np.all(w > 0):
        raise ShapeError("the least-violation kernel needs a QP with blocks and a positive diagonal W")
    x = np.zeros(qp.n_vars)
    eta = np.zeros(qp.n_eq)
    it = least_violation_blocks(w, qp.d, np.ascontiguousarray(qp.C), qp.h, qp.lower, qp.upper,
                                np.asarray(qp.blocks, dtype=np.int64), np.asarray(qp.task_blocks, dtype=np.int64), x,
                                eta, int(max_iter))  # fmt: skip
    return x, eta, int(it)
