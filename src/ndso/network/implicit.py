"""Compiled implicit integration of the coupled robot + LVI-PDNN network (61)/(62).

The network is piecewise linear in u = [x; η]: on a fixed active set S of the projection P_Ω
(which entries of z = u − (Mu + q) are clamped to a bound), the projection error is affine,
e = c_S − A_S u, with A_S's row i the row i of M where i is free and the unit row where i is
clamped, and c_S = −q on free rows, the bound on clamped ones. The field (62) is then
u̇ = γ G(t) (c_S − A_S u) + ΔS(t) with G = I + Mᵀ + ΔD(t) (ΔD = ΔS = 0 for (61)).

Each step of length h is one implicit step of that field with the QP data at t + h,

    (I + h'γ G A_S) u⁺ = u_hist + h'γ G c_S + h' ΔS,

backward Euler with u_hist = u, h' = h, or BDF2 with u_hist = (4u − u⁻)/3, h' = 2h/3 (its
first step is backward Euler). S is the active set *at u⁺*, found by re-solving until the set
no longer changes — a semismooth Newton iteration on the piecewise-linear step equation; it
almost always stops after the first solve. Both methods are A-stable, so the step is not tied
to the network's fastest rate γ(2 + σ²) ≈ 3e5 s⁻¹, and both keep the network's lag behind a
moving equilibrium exact when the equilibrium moves linearly in time; BDF2 is second order
elsewhere. Where the active set changes inside a step, the switch is taken at the step's end
(the largest θ̈ differences from the fine reference sit at those instants, ≈5e-3 rad/s² at
200 µs). The robot moves with θ̈ = P_[ζ⁻, ζ⁺](x) interpolated linearly over the step
(trapezoidal θ̇, exact θ for linear θ̈); the QP data at t + h are taken at the robot state
predicted with θ̈ extrapolated linearly from the last two steps. Blocks of u that do not
interact (one per arm, without ΔD and with block-diagonal W) are solved separately; with W = I
and no avoidance rows each block's step is solved on its task rows
(:func:`ndso.network.reduced.reduced_network_step`, the same step to round-off), else by the
dense LU of :func:`implicit_network_step`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..robot.kernels import pose_scratch
from ..scheme.terms import Reference, qp_terms, qp_terms_buffers
from .coupled import held_kinematics, path_at, record_sample, record_scratch
from .field import projection_side
from .perturbation import N_WAVES, perturbation_matrices_into
from .reduced import reduced_network_step, reduced_scratch
from .rows import fill_rows, rows_into_lvi

__all__ = [
    "ImplicitState",
    "ImplicitOptions",
    "LVIData",
    "StepScratch",
    "step_scratch",
    "lu_solve_transposed",
    "implicit_network_step",
    "lvi_data",
    "lvi_data_sparse",
    "network_run_implicit",
]


class ImplicitState(NamedTuple):
    """The state of the implicit integration, updated in place.

    q, dq (N,); u = [x; η] (N + M,), or [x; η; μ] (N + M + P,) with avoidance rows; u_prev:
    u one step back (NaN before the first step: no BDF2 history); acc_prev (N,): θ̈ one step
    back (NaN at the start: no extrapolation); act (as u) int: the projection's active set
    carried between steps; h_last (1,): the last (sub)step [s].
    """

    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray
    u_prev: np.ndarray
    acc_prev: np.ndarray
    act: np.ndarray
    h_last: np.ndarray


class ImplicitOptions(NamedTuple):
    """Options of the implicit integration.

    γ [1/s]; ``max_sets``: linear solves per step before the active-set search gives up;
    ``bdf2`` (False: backward Euler); a step that starts with ‖e‖∞ above ``refine_error`` is
    taken as ``refine`` substeps.
    """

    gamma: float
    max_sets: int
    bdf2: bool
    refine: int
    refine_error: float


class LVIData(NamedTuple):
    """The LVI (59) at one instant: M (L, L), q_lvi (L,) and Ω = [lower, upper] (L,), L = N + M."""

    M: np.ndarray
    q_lvi: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class StepScratch(NamedTuple):
    """Scratch of one block's implicit step, for blocks of up to Lmax entries.

    K, Ml, Gt (Lmax, Lmax): the step matrix's transpose, the block's rows of M and the gain's (hγG)ᵀ;
    c, rhs, u_old (Lmax,); act_new, piv (Lmax,) int.
    """

    K: np.ndarray
    Ml: np.ndarray
    Gt: np.ndarray
    c: np.ndarray
    rhs: np.ndarray
    u_old: np.ndarray
    act_new: np.ndarray
    piv: np.ndarray


@njit(cache=True)
def step_scratch(Lmax):
    """A :class:`StepScratch` for blocks of up to Lmax entries."""
    return StepScratch(np.empty((Lmax, Lmax)), np.empty((Lmax, Lmax)), np.empty((Lmax, Lmax)), np.empty(Lmax),
                       np.empty(Lmax), np.empty(Lmax), np.empty(Lmax, np.int64), np.empty(Lmax, np.int64))  # fmt: skip


@njit(cache=True, _nrt=False)  # allocates nothing; the network's steps (no reference counting) call it
def lu_solve_transposed(Kt, b, L, piv):
    """Solve K y = b for K = Kt[:L, :L]ᵀ, given as its transpose, by LU with partial pivoting (y in b).

    Overwrites Kt and b. The arithmetic is that of row-oriented Gaussian elimination on K (the
    same products and sums in the same order), laid out on Kᵀ so that the elimination's inner
    loops run along rows of Kt. Returns False if a pivot is zero (singular K).
    """
    for c in range(L):
        p = c
        big = abs(Kt[c, c])
        for r in range(c + 1, L):
            v = abs(Kt[c, r])
            if v > big:
                big = v
                p = r
        if big == 0.0:
            return False
        piv[c] = p
        if p != c:  # rows c and p of K are columns c and p of Kt
            for j in range(L):
                tmp = Kt[j, c]
                Kt[j, c] = Kt[j, p]
                Kt[j, p] = tmp
            tmp = b[c]
            b[c] = b[p]
            b[p] = tmp
        inv = 1.0 / Kt[c, c]
        w = L - c - 1
        lc = Kt[c, c + 1 : L]  # the multipliers of column c of K, below the pivot
        bc = b[c]
        tail = b[c + 1 : L]
        for r in range(w):
            lc[r] = lc[r] * inv
            tail[r] -= lc[r] * bc
        for j in range(c + 1, L):
            g = Kt[j, c]
            if g != 0.0:  # row c of U is zero here (sparse K: weighted W, avoidance rows): nothing to subtract
                # loops over slices from 0, not over c + 1:L, so that LLVM vectorises them (an index
                # that might be negative keeps Numba's wraparound and the loop scalar); each entry
                # is the same product and difference as before
                kj = Kt[j, c + 1 : L]
                for r in range(w):
                    kj[r] -= lc[r] * g
    for r in range(L - 1, -1, -1):
        s = b[r]
        for j in range(r + 1, L):
            s -= Kt[j, r] * b[j]
        b[r] = s / Kt[r, r]
    return True


@njit(cache=True)
def _active_set(u, M, qv, ulo, uhi, idx, L, act):
    """Fill act[:L] with −1/0/+1 (clamped low / free / clamped high) at u; return ‖e‖∞ on the block."""
    err = 0.0
    for a in range(L):
        i = idx[a]
        s = 0.0
        for b in range(L):
            s += M[i, idx[b]] * u[idx[b]]
        act[a], e = projection_side(u[i] - s - qv[i], u[i], ulo[i], uhi[i])
        err = max(err, abs(e))
    return err


@njit(cache=True, _nrt=False)  # allocates nothing; called from the network's steps
def _block_active_set(x, Ml, qv, ulo, uhi, idx, L, act):
    """As :func:`_active_set` at the block's u = x[:L], its rows of M gathered in Ml[:L, :L] (the same sums).

    Four rows' sums run side by side: each is the same chain of products and sums in the same
    order (the same bits), but four independent chains do not wait on one another's additions.
    """
    err = 0.0
    a = 0
    while a + 4 <= L:
        m0 = Ml[a, :L]
        m1 = Ml[a + 1, :L]
        m2 = Ml[a + 2, :L]
        m3 = Ml[a + 3, :L]
        s0 = s1 = s2 = s3 = 0.0
        for b in range(L):
            xb = x[b]
            s0 += m0[b] * xb
            s1 += m1[b] * xb
            s2 += m2[b] * xb
            s3 += m3[b] * xb
        for k, s in ((0, s0), (1, s1), (2, s2), (3, s3)):
            i = idx[a + k]
            act[a + k], e = projection_side(x[a + k] - s - qv[i], x[a + k], ulo[i], uhi[i])
            err = max(err, abs(e))
        a += 4
    for r in range(a, L):
        i = idx[r]
        s = 0.0
        mrow = Ml[r, :L]
        for b in range(L):
            s += mrow[b] * x[b]
        act[r], e = projection_side(x[r] - s - qv[i], x[r], ulo[i], uhi[i])
        err = max(err, abs(e))
    return err


@njit(cache=True, _nrt=False)  # as ndso.network.coupled.held_kinematics
def implicit_network_step(u, u_hist, lvi, dDt, dS, h_step, gamma, idx, L, act, scratch, max_sets):
    """Solve u⁺ = u_hist + h (γ G e(u⁺) + ΔS) on the block ``idx[:L]`` of u (u⁺ into u).

    Backward Euler is u_hist = u, h the step; BDF2 is u_hist = (4u − u⁻)/3 and ⅔ of the step
    (``h_step`` [s] is that h). ``lvi``: :class:`LVIData` at t + h; ``dDt`` (N, N) the
    transpose ΔDᵀ of the perturbation of the gain G = I + Mᵀ + ΔD and ``dS`` (N,) the additive
    one, also at t + h; ``act`` holds the active-set guess on entry and the set at u⁺ on
    return; ``scratch``: :class:`StepScratch` (its Ml unused when the block is the whole state,
    in order). Returns (‖e(u⁺)‖∞ on the block, number of linear solves); solves = max_sets + 1
    means the active set did not settle (the last solve is kept).
    """
    M, qv, ulo, uhi = lvi
    K, Ml, Gt, c, rhs, u_old, act_new, piv = scratch
    h = h_step
    hg = h * gamma
    whole = L == M.shape[0]  # the block is the whole state in order (a perturbed run): M is its own block
    for a in range(L):
        if idx[a] != a:
            whole = False
    if whole:
        for a in range(L):
            u_old[a] = u_hist[a]
            for b in range(L):
                Gt[a, b] = hg * (M[a, b] + dDt[a, b])  # (hγG)ᵀ: row k is column k of hγG
            Gt[a, a] += hg
        Ml = M
    else:
        for a in range(L):
            i = idx[a]
            u_old[a] = u_hist[i]
            for b in range(L):
                Ml[a, b] = M[i, idx[b]]
                Gt[a, b] = hg * (M[i, idx[b]] + dDt[i, idx[b]])
            Gt[a, a] += hg
    solves = 0
    err = 0.0
    for _ in range(max_sets):
        # K = I + hγ G A_S, built as its transpose in K: row b of Kᵀ gains (A_S)[k, b] times row k
        # of (hγG)ᵀ, k ascending, skipping the zeros of M's rows (J has 3 or 6 rows per arm, W is
        # diagonal or per arm), so each entry is the same sum in the same order as the row-by-row
        # product would give; the LU then works on the transpose
        for a in range(L):
            for b in range(L):
                K[a, b] = 0.0
            K[a, a] = 1.0
        for k in range(L):
            i = idx[k]
            if act[k] == 0:
                c[k] = -qv[i]
                for b in range(L):
                    v = Ml[k, b]
                    if v != 0.0:
                        for a in range(L):
                            K[b, a] += Gt[k, a] * v
            else:
                c[k] = ulo[i] if act[k] < 0 else uhi[i]
                for a in range(L):
                    K[k, a] += Gt[k, a]
        for a in range(L):
            rhs[a] = 0.0
        for k in range(L):
            ck = c[k]
            for a in range(L):
                rhs[a] += Gt[k, a] * ck
        for a in range(L):
            rhs[a] = u_old[a] + rhs[a] + h * dS[idx[a]]
        solves += 1
        if not lu_solve_transposed(K, rhs, L, piv):
            return np.inf, solves
        for a in range(L):
            u[idx[a]] = rhs[a]
        err = _block_active_set(rhs, Ml, qv, ulo, uhi, idx, L, act_new)
        same = True
        for a in range(L):
            if act_new[a] != act[a]:
                same = False
            act[a] = act_new[a]
        if same:
            return err, solves
    return err, solves + 1


@njit(cache=True)
def lvi_data(W, J, terms, varpi, rows, out):
    """M = [[W, −Jᵀ], [J, 0]], q = [d; −h] and Ω = [ζ⁻, ζ⁺] × [−ϖ, ϖ] of the LVI into ``out`` (:class:`LVIData`).

    ``terms``: :class:`ndso.scheme.terms.QPTerms`; ``rows``: :class:`ndso.scheme.terms.Sparsity`.
    Every entry of ``out.M`` is written (W read whole); the integrator's own loop uses
    :func:`lvi_data_sparse`.
    """
    M = out.M
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            M[i, j] = 0.0
    n = terms.d.shape[0]
    lvi_data_sparse(W, J, terms, varpi, rows, np.zeros(n, np.int64), np.full(n, n, np.int64), out)


@njit(cache=True, _nrt=False)  # as ndso.network.coupled.held_kinematics
def lvi_data_sparse(W, J, terms, varpi, rows, wlo, whi, out):
    """As :func:`lvi_data`, writing only the entries that can be non-zero: cost O(nnz), not O((N + M)²).

    Row i of W is read in columns wlo[i]:whi[i] only (its block), row r of J in rlo[r]:rhi[r].
    ``out.M`` must start at zero; the entries outside the pattern are never written, so they stay
    zero. This is what keeps a run of K arms linear in K.
    """
    d, h, lo, hi = terms
    rlo, rhi = rows.rlo, rows.rhi
    M, qv, ulo, uhi = out
    n = d.shape[0]
    m = h.shape[0]
    for i in range(n):
        for j in range(wlo[i], whi[i]):
            M[i, j] = W[i, j]
        qv[i] = d[i]
        ulo[i] = lo[i]
        uhi[i] = hi[i]
    for r in range(m):
        for j in range(rlo[r], rhi[r]):
            M[n + r, j] = J[r, j]
            M[j, n + r] = -J[r, j]
        qv[n + r] = -h[r]
        ulo[n + r] = -varpi
        uhi[n + r] = varpi


@njit(cache=True)
def network_run_implicit(
    chains, sp, state, held, steps, path, scheme, W, blocks, opts, pert, rec, counts, rec_idx, rows=None
):
    """Advance ``steps`` by BDF2 (``opts.bdf2``) or backward Euler; record every ``rec.every`` steps.

    ``state``: :class:`ImplicitState`; ``opts``: :class:`ImplicitOptions`; ``W`` (N, N);
    ``blocks`` = (bidx, bstart, wlo, whi): the blocks of u solved separately are
    ``bidx[bstart[b]:bstart[b+1]]``, and row i of W is non-zero only in columns wlo[i]:whi[i]; the other bundles as in
    :func:`ndso.network.explicit.network_run`. A step that starts with the network's error
    ‖e‖∞ above ``opts.refine_error`` is taken as ``opts.refine`` substeps (variable-step BDF2).
    ``counts`` += (linear solves, block steps whose active set did not settle within
    ``max_sets`` solves or whose matrix was singular — the block then keeps its last solve, or
    its old u —, refined steps). Returns the next free record index; on the last chunk the state
    at i1 is recorded too.

    ``rows`` (optional :class:`ndso.network.rows.NetworkRows`): avoidance rows, filled at the
    state each QP is built at; u = [x; η; μ] (``state`` sized N + M + P, ``blocks`` from
    :func:`ndso.network.rows.row_blocks`). Omitted, the branches are compiled out.
    """
    q, u = state.q, state.u
    bidx, bstart = blocks[0], blocks[1]
    n = q.shape[0]
    m = path.R.shape[1]
    N = u.shape[0]  # n + m, or n + m + P with rows
    ref = Reference(np.empty(m), np.empty(m), np.empty(m))
    terms = qp_terms_buffers(n, m)
    acc = np.empty(n)
    acc_new = np.empty(n)
    q_pred = np.empty(n)
    dq_pred = np.empty(n)
    lvi = LVIData(np.zeros((N, N)), np.empty(N), np.empty(N), np.empty(N))  # M zero off its pattern
    dDt = np.zeros((N, N))  # ΔD(t)ᵀ of (62); stays zero for (61)
    dS = np.zeros(N)
    u_hist = np.empty(N)
    waves = np.empty(N_WAVES)
    Lmax = 0
    for b in range(bstart.shape[0] - 1):
        Lmax = max(Lmax, bstart[b + 1] - bstart[b])
    scratch = step_scratch(Lmax)
    act_b = np.empty(Lmax, np.int64)
    # blocks with W = I, no ΔD and no rows are solved on their task rows (ndso.network.reduced);
    # nxb[b]: block b's joints, which come first in it
    reduced = not pert.perturbed and rows is None
    for r in range(n):
        for j in range(n):
            if W[r, j] != (1.0 if r == j else 0.0):
                reduced = False
    nxb = np.zeros(bstart.shape[0] - 1, np.int64)
    for b in range(bstart.shape[0] - 1):
        for a in range(bstart[b], bstart[b + 1]):
            if bidx[a] < n:
                if a - bstart[b] != nxb[b]:
                    reduced = False  # a joint after a multiplier: not the layout the reduced step reads
                nxb[b] += 1
    rscr = reduced_scratch(Lmax, Lmax)
    kin = pose_scratch(n, path.Q.shape[1])
    quat = np.empty((path.Q.shape[1], 4))
    rscratch = record_scratch(n, m, path.Q.shape[1])
    work = _ImplicitWork(W, reduced, ref, terms, acc, acc_new, q_pred, dq_pred, lvi, dDt, dS, u_hist, waves, scratch,
                         act_b, rscr, kin, quat, rscratch, nxb)  # fmt: skip
    return _implicit_steps(chains, sp, state, held, steps, path, scheme, blocks, opts, pert, rec, counts, rec_idx, rows,
                           work)  # fmt: skip


class _ImplicitWork(NamedTuple):
    """W, whether the blocks take the reduced step, and the buffers of :func:`_implicit_steps`.

    Made by :func:`network_run_implicit`, which allocates the buffers.
    """

    W: np.ndarray
    reduced: bool
    ref: Reference
    terms: object
    acc: np.ndarray
    acc_new: np.ndarray
    q_pred: np.ndarray
    dq_pred: np.ndarray
    lvi: LVIData
    dDt: np.ndarray
    dS: np.ndarray
    u_hist: np.ndarray
    waves: np.ndarray
    scratch: StepScratch
    act_b: np.ndarray
    rscr: object
    kin: object
    quat: np.ndarray
    rscratch: object
    nxb: np.ndarray


@njit(cache=True, _nrt=False)
def _implicit_steps(chains, sp, state, held, steps, path, scheme, blocks, opts, pert, rec, counts, rec_idx, rows, work):
    """The steps of :func:`network_run_implicit`, with W, the reduced-step choice and the buffers in ``work``.

    Compiled without Numba's reference counting (``_nrt=False``): it allocates nothing, and an
    atomic incref/decref per array view and call took ≈13 % of a perturbed run's time. Its hot
    kernels state ``_nrt=False`` too (Numba keeps one build per signature whichever flag its
    first caller had); ``fill_rows`` (avoidance rows), whose link points allocate, states
    ``_nrt=True``. The caller holds every array for the call's duration.
    """
    q, dq, u, u_prev, acc_prev, act, h_last = state
    bidx, bstart, wlo, whi = blocks
    gamma, max_sets = opts.gamma, opts.max_sets
    n = q.shape[0]
    m = path.R.shape[1]
    N = u.shape[0]
    dt = steps.dt
    varpi = scheme.varpi
    W, reduced, ref, terms, acc, acc_new, q_pred, dq_pred, lvi, dDt, dS, u_hist = work[:12]
    waves, scratch, act_b, rscr, kin, quat, rscratch, nxb = work[12:]
    # the QP data at t_i0 and the state, for the first record and the first active-set guess
    t = steps.i0 * dt
    path_at(t, path, ref, quat)
    held_kinematics(chains, q, dq, t, steps.i0 % steps.kin_every == 0, held, sp, quat, kin)
    crossed = qp_terms(q, dq, held.f, held.J, held.Jd, ref, scheme, sp, terms)
    lvi_data_sparse(W, held.J, terms, varpi, sp, wlo, whi, lvi)
    if rows is not None:
        fill_rows(chains, rows, q, dq)
        rows_into_lvi(rows, n, m, varpi, lvi)
    err = 0.0
    for b in range(bstart.shape[0] - 1):
        idx = bidx[bstart[b] : bstart[b + 1]]
        err = max(err, _active_set(u, lvi.M, lvi.q_lvi, lvi.lower, lvi.upper, idx, idx.shape[0], act_b))
    for j in range(n):
        acc[j] = min(max(u[j], terms.lower[j]), terms.upper[j])
        if np.isnan(acc_prev[j]):
            acc_prev[j] = acc[j]
    i1 = steps.i1
    end = i1 + 1 if steps.last_chunk else i1
    for i in range(steps.i0, end):
        t = i * dt
        if i % rec.every == 0:
            record_sample(rec, rec_idx, t, q, dq, acc, ref, held.J, terms, err, crossed, chains, sp, quat, rscratch)
            rec_idx += 1
        if i == i1:
            break
        # where the network is far from equilibrium (mostly where the QP is infeasible, so that
        # η runs away) its trajectory is sensitive to the step: take ``refine`` substeps there
        k_sub = opts.refine if err > opts.refine_error else 1
        hs = dt / k_sub
        for sub in range(k_sub):
            tn = t + (sub + 1) * hs
            omega = hs / h_last[0]  # step ratio for the extrapolations and BDF2
            # robot state at tn predicted with θ̈ extrapolated linearly, and the QP data there
            for j in range(n):
                a_pred = acc[j] + omega * (acc[j] - acc_prev[j])
                q_pred[j] = q[j] + hs * dq[j] + hs * hs / 6.0 * (2.0 * acc[j] + a_pred)
                dq_pred[j] = dq[j] + 0.5 * hs * (acc[j] + a_pred)
            # exact kinematics on the held schedule, and at every substep of a refined step
            exact = k_sub > 1 or (i + 1) % steps.kin_every == 0
            path_at(tn, path, ref, quat)
            held_kinematics(chains, q_pred, dq_pred, tn, exact, held, sp, quat, kin)
            crossed = qp_terms(q_pred, dq_pred, held.f, held.J, held.Jd, ref, scheme, sp, terms)
            lvi_data_sparse(W, held.J, terms, varpi, sp, wlo, whi, lvi)
            if rows is not None:
                fill_rows(chains, rows, q_pred, dq_pred)
                rows_into_lvi(rows, n, m, varpi, lvi)
            if pert.perturbed:
                perturbation_matrices_into(tn, pert, waves, dDt, dS)
            # variable-step BDF2 once a step back is known and the step grows at most 2× (its
            # zero-stability bound is 1 + √2), backward Euler otherwise
            heff = hs
            for r in range(N):
                u_hist[r] = u[r]
            if opts.bdf2 and not np.isnan(u_prev[0]) and omega <= 2.0:
                heff = hs * (1.0 + omega) / (1.0 + 2.0 * omega)
                c1 = (1.0 + omega) ** 2 / (1.0 + 2.0 * omega)
                c2 = omega * omega / (1.0 + 2.0 * omega)
                for r in range(N):
                    u_hist[r] = c1 * u[r] - c2 * u_prev[r]
            for r in range(N):
                u_prev[r] = u[r]
            err = 0.0
            for b in range(bstart.shape[0] - 1):
                idx = bidx[bstart[b] : bstart[b + 1]]
                L = idx.shape[0]
                for kk in range(L):
                    act_b[kk] = act[idx[kk]]
                e_b, solves = np.inf, 0
                if reduced:
                    e_b, solves = reduced_network_step(u, u_hist, lvi, dS, heff, gamma, idx, nxb[b], L, act_b, rscr,
                                                       max_sets)  # fmt: skip
                if solves == 0:  # the dense step: perturbed, weighted, with rows, or declined
                    e_b, solves = implicit_network_step(u, u_hist, lvi, dDt, dS, heff, gamma, idx, L, act_b, scratch,
                                                        max_sets)  # fmt: skip
                for kk in range(L):
                    act[idx[kk]] = act_b[kk]
                err = max(err, e_b)
                counts[0] += min(solves, max_sets)
                if solves > max_sets or not np.isfinite(e_b):  # unsettled, or a singular step matrix
                    counts[1] += 1
            for j in range(n):
                acc_new[j] = min(max(u[j], terms.lower[j]), terms.upper[j])
                q[j] += hs * dq[j] + hs * hs / 6.0 * (2.0 * acc[j] + acc_new[j])
                dq[j] += 0.5 * hs * (acc[j] + acc_new[j])
                acc_prev[j] = acc[j]
                acc[j] = acc_new[j]
            h_last[0] = hs
        if k_sub > 1:
            counts[2] += 1
    return rec_idx
