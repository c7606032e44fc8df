r"""The compiled controller step with collision avoidance: the barrier rows joined to the scheme's QP.

:class:`AvoidingController` is :class:`ndso.Controller` plus, in the same compiled call, the
rows −J_d θ̈ ≤ J̇_dθ̇ + k₁ḋ + k₂(d − d_safe) of every pair within the influence distance
(:func:`ndso.collision.rows.barrier_rows`), solved with the QP by the projected dual Newton
method of :mod:`ndso.solvers.dual_newton_rows`. One step:

1. the plain controller step (:func:`ndso.controller._step_at`: path at t, kinematics, the
   QP's terms, jerk folding, the per-arm dual Newton);
2. the barrier rows at (θ, θ̇) — P of them — from the chain points of the plain step's joint
   frames and hands (``zo`` and f of :func:`ndso.controller._core`) when every arm has a
   position task, else from their own pass of frames (:func:`_barrier_rows`); with P = 0 the
   plain answer is the step's, bit for bit the same as :meth:`ndso.Controller.step`;
3. with P > 0: if the plain θ̈ meets every row it is also the solution with the rows (μ = 0);
   otherwise the QP with the rows is solved, warm-started from the last step's multipliers
   (μ remembered per pair), extrapolated linearly in t when the two steps before were also
   solved with rows (as the plain step extrapolates η).

The step is compiled without Numba's reference counting (``_nrt=False``, see
:func:`_avoid_step`) and takes its collision arrays in two buffers: at 1 kHz the atomic
increfs per array and the dispatch per argument cost more than the arithmetic.

When the compiled solvers cannot answer — the QP with the rows is infeasible (the rows, the
box and the task cannot all be met; the dual iteration does not settle) or degenerate — the
exact qpsolvers solver answers in Python with the rows (limits first, then the rows, then the
task; :mod:`ndso.solvers.exact`): ``last_status`` is then that solver's status (INFEASIBLE;
LEAST_VIOLATION when its backend gave up; SOLVED for a degenerate but feasible QP),
``last_violations`` names the rows or task rows given up, and ``fallbacks`` counts the step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..controller import Controller, _as_vector, _step_at
from ..exceptions import ConfigError, ShapeError
from ..robot.kernels import Chains, _frames_block
from ..scheme import QP, SchemeSettings
from ..solvers.base import SolveStatus, Violation
from ..solvers.dual_newton_rows import RowsWork, dual_newton_rows_solve
from ..solvers.exact import ExactQPSolver
from ..task import Task
from .avoidance import AvoidanceSettings
from .broadphase import candidate_pairs
from .closest import segment_params
from .distance import LINK_LINK, Geometry, LinkPoints, PairScratch, PairTerms, min_norm2, pair_terms
from .model import CollisionModel
from .rows import BarrierParams, CollisionScratch, put_row

__all__ = ["AvoidingController"]

_F64 = np.dtype(np.float64)
_SOLVED = SolveStatus.SOLVED
#: return codes of :func:`_avoid_step` beyond those of the plain step
_ROWS_FALLBACK = -4
#: the rows' dual iteration: tolerance (relative KKT residual) and cap
_TOL, _MAX_ITER = 1e-12, 100


@njit(cache=True)
def _points(chains, q, dq, pts, work, T, tmp):
    """:func:`ndso.collision.points.link_points` from one pass of frames per arm (O(N²), not O(N³)).

    ``work`` (5N + K + 1, 3): z, o (the joints' axes and origins), ż, (unused: N), f, then the
    points' velocities (N + K); T, tmp (4, 4).
    pts.J must hold zeros outside each point's own columns (it is only written inside them).
    """
    n = q.shape[0]
    z, o, zd, vel = work[:n], work[n : 2 * n], work[2 * n : 3 * n], work[4 * n + 1 :]
    f = work[4 * n]
    for arm in range(chains.bases.shape[0]):
        s, e = chains.starts[arm], chains.starts[arm + 1]
        _frames_block(chains.pre, chains.kind, chains.tip[arm], chains.offset, chains.bases[arm], q, s, e, z, o, T,
                      tmp, f, 0)  # fmt: skip
        _arm_points(chains.kind, dq, pts, z, o, f, 0, s, e, arm, zd, vel)


@njit(cache=True)
def _arm_points(kind, dq, pts, z, o, f, row, s, e, arm, zd, vel):
    """The chain points of the arm owning joints s:e (its joint origins, then its hand), from its frames.

    z, o (N, 3): the joints' axes and origins (:func:`ndso.robot.kernels._frames_block`), f[row:row + 3]
    the hand's position; zd (N, 3): scratch for ż; vel (K_p, 3): the points' velocities Jθ̇
    [m/s] are written there (stacked as the points). The Jacobians are written column by
    column (O(N²) entries); the velocities and J̇θ̇ (the points' accelerations at θ̈ = 0) by the
    recursion from link to link (O(N)): with ω, α the angular velocity and acceleration of the
    link carrying o_i and the hand, d = o_{i+1} − o_i (or f − o_i),

        ȯ_{i+1} = ȯ_i + ω × d (+ θ̇_i z_i, prismatic i),
        J̇θ̇_{i+1} = J̇θ̇_i + α × d + ω × (ω × d) (+ 2 θ̇_i ω × z_i, prismatic i),
        revolute i: ω ← ω + θ̇_i z_i, α ← α + θ̇_i ω × z_i (ω before joint i),

    which is Σ_i θ̇_i (ż_i × (p − o_i) + z_i × (ṗ − ȯ_i)) (revolute), Σ_i θ̇_i ż_i (prismatic) of
    :mod:`ndso.collision.distance` summed link by link.
    """
    w0 = w1 = w2 = 0.0  # ω of the link before joint i
    l0 = l1 = l2 = 0.0  # α of that link (θ̈ = 0)
    v0 = v1 = v2 = 0.0  # ȯ_i
    c0 = c1 = c2 = 0.0  # J̇θ̇ of o_i
    first = s + arm
    for i in range(s, e + 1):
        if i > s:
            if i < e:
                dx, dy, dz = o[i, 0] - o[i - 1, 0], o[i, 1] - o[i - 1, 1], o[i, 2] - o[i - 1, 2]
            else:
                dx, dy, dz = f[row] - o[i - 1, 0], f[row + 1] - o[i - 1, 1], f[row + 2] - o[i - 1, 2]
            u0, u1, u2 = w1 * dz - w2 * dy, w2 * dx - w0 * dz, w0 * dy - w1 * dx  # ω × d
            v0 += u0
            v1 += u1
            v2 += u2
            c0 += (l1 * dz - l2 * dy) + (w1 * u2 - w2 * u1)
            c1 += (l2 * dx - l0 * dz) + (w2 * u0 - w0 * u2)
            c2 += (l0 * dy - l1 * dx) + (w0 * u1 - w1 * u0)
            if kind[i - 1] != 0:
                r = dq[i - 1]
                v0 += r * z[i - 1, 0]
                v1 += r * z[i - 1, 1]
                v2 += r * z[i - 1, 2]
                c0 += 2.0 * r * zd[i - 1, 0]
                c1 += 2.0 * r * zd[i - 1, 1]
                c2 += 2.0 * r * zd[i - 1, 2]
        idx = first + i - s
        pts.c[idx, 0], pts.c[idx, 1], pts.c[idx, 2] = c0, c1, c2
        vel[idx, 0], vel[idx, 1], vel[idx, 2] = v0, v1, v2
        if i == e:
            break
        zd[i, 0] = w1 * z[i, 2] - w2 * z[i, 1]
        zd[i, 1] = w2 * z[i, 0] - w0 * z[i, 2]
        zd[i, 2] = w0 * z[i, 1] - w1 * z[i, 0]
        if kind[i] == 0:
            r = dq[i]
            l0 += r * zd[i, 0]
            l1 += r * zd[i, 1]
            l2 += r * zd[i, 2]
            w0 += r * z[i, 0]
            w1 += r * z[i, 1]
            w2 += r * z[i, 2]
    for j in range(e - s + 1):
        idx = first + j
        if s + j < e:
            p0, p1, p2 = o[s + j, 0], o[s + j, 1], o[s + j, 2]
        else:
            p0, p1, p2 = f[row], f[row + 1], f[row + 2]
        pts.P[idx, 0], pts.P[idx, 1], pts.P[idx, 2] = p0, p1, p2
        for i in range(s, s + j):
            if kind[i] == 0:
                rx, ry, rz = p0 - o[i, 0], p1 - o[i, 1], p2 - o[i, 2]
                pts.J[idx, 0, i] = z[i, 1] * rz - z[i, 2] * ry
                pts.J[idx, 1, i] = z[i, 2] * rx - z[i, 0] * rz
                pts.J[idx, 2, i] = z[i, 0] * ry - z[i, 1] * rx
            else:
                pts.J[idx, 0, i], pts.J[idx, 1, i], pts.J[idx, 2, i] = z[i, 0], z[i, 1], z[i, 2]


@njit(cache=True)
def _arm_columns(starts, point):
    """The columns [s, e) of the arm owning chain point ``point`` (points are stacked arm after arm)."""
    a = 0
    while a + 1 < starts.shape[0] - 1 and starts[a + 1] + a + 1 <= point:
        a += 1
    return starts[a], starts[a + 1]


@njit(cache=True)
def _link_link(geom, pts, vel, dq, k, out, starts):
    """Row k of ``out`` for a link–link pair: :func:`ndso.collision.distance.pair_terms` without allocations.

    The same witness (Ericson's clamping, :func:`ndso.collision.closest.segment_segment`) and the
    same J̇_dθ̇ with the witness' sliding along the free segments (min-norm solve, k ≤ 2). A
    link's points move with its own arm's joints only (``starts``: the arms' first joints), so
    only those columns are read, and J_d is accumulated there directly (no J_p₁ − J_p₂ array);
    the witnesses' and segments' rates are blended from the points' velocities ``vel`` (K_p, 3)
    (J θ̇ of :func:`_arm_points`), not summed over the columns.
    """
    n = dq.shape[0]
    i, j = geom.pair_i[k], geom.pair_j[k]
    ia, ib, jc, jd = geom.link_a[i], geom.link_b[i], geom.link_a[j], geom.link_b[j]
    P = pts.P
    d1x, d1y, d1z = P[ib, 0] - P[ia, 0], P[ib, 1] - P[ia, 1], P[ib, 2] - P[ia, 2]
    d2x, d2y, d2z = P[jd, 0] - P[jc, 0], P[jd, 1] - P[jc, 1], P[jd, 2] - P[jc, 2]
    rx, ry, rz = P[ia, 0] - P[jc, 0], P[ia, 1] - P[jc, 1], P[ia, 2] - P[jc, 2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    c = d1x * rx + d1y * ry + d1z * rz
    s, t = segment_params(a, b, c, e, f)
    J, cc = pts.J, pts.c
    rho = geom.link_radius[i] + geom.link_radius[j]
    r0 = P[ia, 0] + s * d1x - P[jc, 0] - t * d2x
    r1 = P[ia, 1] + s * d1y - P[jc, 1] - t * d2y
    r2 = P[ia, 2] + s * d1z - P[jc, 2] - t * d2z
    dc = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    out.d[k] = dc - rho
    if dc <= 1e-12:
        out.Jd[k, :] = 0.0
        out.dd[k] = 0.0
        out.jdot[k] = 0.0
        return
    n0, n1, n2 = r0 / dc, r1 / dc, r2 / dc
    # J_d = nᵀ(J_p1 − J_p2) at the witnesses, accumulated in each link's arm columns (one arm's
    # columns for a pair of one arm); w = (J_p1 − J_p2) θ̇; ė₁, ė₂ the segments' rates
    Jd = out.Jd
    for c in range(n):
        Jd[k, c] = 0.0
    cs, ce = _arm_columns(starts, ia)
    for c in range(cs, ce):
        j0 = (1.0 - s) * J[ia, 0, c] + s * J[ib, 0, c]
        j1 = (1.0 - s) * J[ia, 1, c] + s * J[ib, 1, c]
        j2 = (1.0 - s) * J[ia, 2, c] + s * J[ib, 2, c]
        Jd[k, c] += n0 * j0 + n1 * j1 + n2 * j2
    cs, ce = _arm_columns(starts, jc)
    for c in range(cs, ce):
        j0 = (1.0 - t) * J[jc, 0, c] + t * J[jd, 0, c]
        j1 = (1.0 - t) * J[jc, 1, c] + t * J[jd, 1, c]
        j2 = (1.0 - t) * J[jc, 2, c] + t * J[jd, 2, c]
        Jd[k, c] -= n0 * j0 + n1 * j1 + n2 * j2
    w0 = (1.0 - s) * vel[ia, 0] + s * vel[ib, 0] - (1.0 - t) * vel[jc, 0] - t * vel[jd, 0]
    w1 = (1.0 - s) * vel[ia, 1] + s * vel[ib, 1] - (1.0 - t) * vel[jc, 1] - t * vel[jd, 1]
    w2 = (1.0 - s) * vel[ia, 2] + s * vel[ib, 2] - (1.0 - t) * vel[jc, 2] - t * vel[jd, 2]
    e10, e11, e12 = vel[ib, 0] - vel[ia, 0], vel[ib, 1] - vel[ia, 1], vel[ib, 2] - vel[ia, 2]
    e20, e21, e22 = vel[jd, 0] - vel[jc, 0], vel[jd, 1] - vel[jc, 1], vel[jd, 2] - vel[jc, 2]
    a0 = (1.0 - s) * cc[ia, 0] + s * cc[ib, 0] - (1.0 - t) * cc[jc, 0] - t * cc[jd, 0]
    a1 = (1.0 - s) * cc[ia, 1] + s * cc[ib, 1] - (1.0 - t) * cc[jc, 1] - t * cc[jd, 1]
    a2 = (1.0 - s) * cc[ia, 2] + s * cc[ib, 2] - (1.0 - t) * cc[jc, 2] - t * cc[jd, 2]
    out.dd[k] = n0 * w0 + n1 * w1 + n2 * w2
    # the free columns E (the segments along which a witness slides) and their rates Ė
    f1 = 0.0 < s < 1.0 and a > 1e-18
    f2 = 0.0 < t < 1.0 and e > 1e-18
    ux, uy, uz, udx, udy, udz = d1x, d1y, d1z, e10, e11, e12  # column 0
    vx, vy, vz, vdx, vdy, vdz = -d2x, -d2y, -d2z, -e20, -e21, -e22  # column 1
    if not f1:
        ux, uy, uz, udx, udy, udz = vx, vy, vz, vdx, vdy, vdz
    nfree = int(f1) + int(f2)
    rd0, rd1, rd2 = w0, w1, w2
    ac0, ac1, ac2 = a0, a1, a2
    if nfree > 0:
        # rhs = Ėᵀ r + Eᵀ w, ż = −G⁺ rhs with G = EᵀE (:func:`ndso.collision.distance.min_norm2`)
        b0 = udx * r0 + udy * r1 + udz * r2 + ux * w0 + uy * w1 + uz * w2
        g00 = ux * ux + uy * uy + uz * uz
        z0 = z1 = 0.0
        if nfree == 1:
            if g00 > 1e-12:
                z0 = -b0 / g00
        else:
            b1 = vdx * r0 + vdy * r1 + vdz * r2 + vx * w0 + vy * w1 + vz * w2
            g01 = ux * vx + uy * vy + uz * vz
            g11 = vx * vx + vy * vy + vz * vz
            p0, p1 = min_norm2(g00, g01, g11, b0, b1)
            z0, z1 = -p0, -p1
        rd0 += ux * z0 + vx * z1
        rd1 += uy * z0 + vy * z1
        rd2 += uz * z0 + vz * z1
        ac0 += udx * z0 + vdx * z1
        ac1 += udy * z0 + vdy * z1
        ac2 += udz * z0 + vdz * z1
    nr = n0 * rd0 + n1 * rd1 + n2 * rd2
    nd0, nd1, nd2 = (rd0 - n0 * nr) / dc, (rd1 - n1 * nr) / dc, (rd2 - n2 * nr) / dc
    out.jdot[k] = nd0 * w0 + nd1 * w1 + nd2 * w2 + n0 * ac0 + n1 * ac1 + n2 * ac2


@njit(cache=True)
def _barrier_rows(chains, geom, params, q, dq, scratch, A_out, b_out, pair_out, work, T, tmp):
    """:func:`ndso.collision.rows.barrier_rows` by :func:`_points`, the broad phase and :func:`_link_link`.

    The same rows, in the same order, to round-off (the tests compare them); none of them
    allocates, which is most of the time they save at 1 kHz. work, T, tmp: as :func:`_points`.
    """
    _points(chains, q, dq, scratch.pts, work, T, tmp)
    n = q.shape[0]
    return _rows_of_points(chains.starts, geom, params, dq, scratch, A_out, b_out, pair_out, work[4 * n + 1 :])


@njit(cache=True)
def _rows_of_points(starts, geom, params, dq, scratch, A_out, b_out, pair_out, vel):
    """The rows of :func:`_barrier_rows` once ``scratch.pts`` and ``vel`` (their velocities) hold this step's
    chain points."""
    count = candidate_pairs(geom, scratch.pts.P, scratch.obs_center, scratch.obs_radius, params.influence, scratch.keep)
    links_only = True
    for c in range(count):
        links_only = links_only and geom.pair_kind[scratch.keep[c]] == LINK_LINK
    if links_only:  # a smaller compiled loop (≈1.5 µs sooner with 10 rows) than the one with every pair type
        return _link_rows(starts, geom, params, dq, scratch, count, A_out, b_out, pair_out, vel)
    return _any_rows(starts, geom, params, dq, scratch, count, A_out, b_out, pair_out, vel)


@njit(cache=True)
def _link_rows(starts, geom, params, dq, scratch, count, A_out, b_out, pair_out, vel):
    """The rows of the ``count`` kept pairs of :func:`_barrier_rows` when they are all link–link pairs."""
    pts, terms = scratch.pts, scratch.terms
    rows = 0
    for c in range(count):
        k = scratch.keep[c]
        _link_link(geom, pts, vel, dq, k, terms, starts)
        rows = put_row(terms, k, params, rows, A_out, b_out, pair_out)
    return rows


@njit(cache=True)
def _any_rows(starts, geom, params, dq, scratch, count, A_out, b_out, pair_out, vel):
    """The rows of the ``count`` kept pairs of :func:`_barrier_rows`, of any pair type."""
    pts, terms = scratch.pts, scratch.terms
    rows = 0
    for c in range(count):
        k = scratch.keep[c]
        if geom.pair_kind[k] == LINK_LINK:
            _link_link(geom, pts, vel, dq, k, terms, starts)
        else:
            pair_terms(geom, pts, dq, k, terms, scratch.pair)
        rows = put_row(terms, k, params, rows, A_out, b_out, pair_out)
    return rows


@njit(cache=True, inline="always")
def _float_layout(n, m, K, L, O, Q):
    """Sizes of the float arrays in :func:`_avoid_step`'s ``cbuf``, in their order: cflat, c3, cmats, ptsJ,
    obs_data, c4, G (n joints, m task rows, K arms, L links, O obstacles, Q pairs)."""
    k = m + Q
    return (4 + L + O + 6 * Q + 2 * m + 5 * k + n + 2, 3 * (3 * (n + K) + O + 10 + 4 * n), (3 * Q + 3 + m) * n,
            (n + K) * 3 * n, 15 * O, 56, k * k)  # fmt: skip


@njit(cache=True, _nrt=False)
def _avoid_step(t, q, dq, paths, rows, flat, zo, frames, ints, x, cints, cbuf):
    """One avoiding step on the controller's packed arrays (:func:`ndso.controller._core`) and the collision ones.

    Compiled without Numba's reference counting (``_nrt=False``): its arrays then come in from
    Python without a meminfo, so neither this step nor the kernels it calls pay an atomic
    incref/decref per array view and call (≈40% of the step's time with them). Numba passes the
    flag on to every callee that does not state its own: the link–link path allocates nothing;
    the plain step :func:`ndso.controller._step_at` is compiled without it too, and the callees
    that allocate state ``_nrt=True`` (the plain step's rescue :func:`ndso.controller._rescue`,
    and :func:`ndso.collision.distance.pair_terms` for obstacle and self pairs). For the same
    reason the collision arrays come in two (Numba's dispatch costs ≈0.13 µs per array argument
    here): ``cints`` and ``cbuf``, the float arrays below one after another (:func:`_float_layout`).

    cints: L, O, Q, then link_a, link_b (L), obs_kind (O), pair_kind, pair_i, pair_j, keep,
    pair_out (Q each), the row count P of this step, how the last step answered with rows (0:
    not, 1: the plain θ̈ met them, 2: solved with them), the free-set work (M + Q), how the step
    before the last answered.
    cbuf holds cflat, c3, cmats, ptsJ, obs_data, c4, G:
    cflat: d_safe, influence, k₁, k₂, link radii (L), the obstacles' bounding radii (O), per
    pair d, ḋ, J̇_dθ̇, b (Q each), μ per pair (Q), the last η with rows (M), then y, g, g_try,
    step, y_try (M + Q each), v (N), then μ per pair and η of the rows' solve before the last
    (Q, M) and the times of the last two rows' solves (2).
    c3 (3K_p + O + 10 + 4N, 3): chain points P and J̇θ̇ (K_p each), obstacle centres (O), the
    pair work α, ė₁, ė₂, w, ṙ, acc, then its sliding axes (3 rows), then the work of :func:`_points`
    (with the points' velocities, K_p).
    cmats (3Q + 3 + M, N): J_d (Q), A (Q), J_p₁ − J_p₂ (3), the solver's [C; −A] (M + Q).
    ptsJ (K_p, 3, N); obs_data (O, 15);
    c4 (14, 4): the free columns E_F, Ė_F, two transforms; G (M + Q, M + Q): the Newton matrix.
    Returns the plain step's code (≥ 0 solved, −1/−2 Python fallback, −3 infeasible) or −4:
    the QP with its rows needs the Python fallback.
    """
    n = q.shape[0]
    m = (rows.shape[0] - 21) // 2
    L, O, Q = cints[0], cints[1], cints[2]
    K = ints[ints.shape[0] - 4]  # the controller's layout constants K, G, plain, m_k end ints
    G_blocks = ints[ints.shape[0] - 3]
    kp = n + K
    nf, n3, nm, nj, no, _, ng = _float_layout(n, m, K, L, O, Q)
    e = nf
    cflat = cbuf[:e]
    c3 = cbuf[e : e + n3].reshape((n3 // 3, 3))
    e += n3
    cmats = cbuf[e : e + nm].reshape((nm // n, n))
    e += nm
    ptsJ = cbuf[e : e + nj].reshape((kp, 3, n))
    e += nj
    obs_data = cbuf[e : e + no].reshape((O, 15))
    e += no
    c4 = cbuf[e : e + 56].reshape((14, 4))
    e += 56
    G = cbuf[e : e + ng].reshape((m + Q, m + Q))
    i = 3
    link_a, link_b = cints[i : i + L], cints[i + L : i + 2 * L]
    i += 2 * L
    obs_kind = cints[i : i + O]
    i += O
    pair_kind, pair_i, pair_j = cints[i : i + Q], cints[i + Q : i + 2 * Q], cints[i + 2 * Q : i + 3 * Q]
    keep, pair_out = cints[i + 3 * Q : i + 4 * Q], cints[i + 4 * Q : i + 5 * Q]
    i += 5 * Q
    slot = i  # P, then the rows-warm flag
    free = cints[i + 2 : i + 2 + m + Q]
    f = 4
    link_radius = cflat[f : f + L]
    obs_radius = cflat[f + L : f + L + O]
    f += L + O
    dist, ddot, jdot, bvec, mu_pair = (cflat[f : f + Q], cflat[f + Q : f + 2 * Q], cflat[f + 2 * Q : f + 3 * Q],
                                       cflat[f + 3 * Q : f + 4 * Q], cflat[f + 4 * Q : f + 5 * Q])  # fmt: skip
    f += 5 * Q
    eta_rows = cflat[f : f + m]
    f += m
    k = m + Q
    y, g, g_try = cflat[f : f + k], cflat[f + k : f + 2 * k], cflat[f + 2 * k : f + 3 * k]
    step, y_try, v = cflat[f + 3 * k : f + 4 * k], cflat[f + 4 * k : f + 5 * k], cflat[f + 5 * k : f + 5 * k + n]
    f += 5 * k + n
    mu_prev, eta_prev, t_rows = cflat[f : f + Q], cflat[f + Q : f + Q + m], cflat[f + Q + m : f + Q + m + 2]
    s = 2 * kp + O
    geom = Geometry(link_a, link_b, link_radius, obs_kind, obs_data, pair_kind, pair_i, pair_j)
    pair = PairScratch(cmats[2 * Q : 2 * Q + 3], c3[s], c3[s + 1], c3[s + 2], c3[s + 3], c3[s + 4], c3[s + 5],
                       c3[s + 6 : s + 9], c4[:3], c4[3:6])  # fmt: skip
    scratch = CollisionScratch(LinkPoints(c3[:kp], ptsJ, c3[kp : 2 * kp]), PairTerms(dist, cmats[:Q], ddot, jdot),
                               keep, c3[2 * kp : 2 * kp + O], obs_radius, pair)  # fmt: skip
    starts = ints[: K + 1]
    chains = Chains(frames[:n], ints[K + 1 + 2 * m : K + 1 + 2 * m + n], frames[n : n + K], rows[0],
                    frames[n + K : n + 2 * K], starts)  # fmt: skip
    if not np.isfinite(t):
        return -1
    for j in range(n):
        if not (np.isfinite(q[j]) and np.isfinite(dq[j])):
            return -1  # the caller validates and raises
    A = cmats[Q : 2 * Q]
    before = cints[slot + 1]  # how the last step answered with rows; cints[slot + 1] gets this step's
    before2 = cints[slot + 2 + m + Q]
    cints[slot + 2 + m + Q] = before
    it = _step_at(t, q, dq, paths, rows, flat, zo, frames, ints, x)
    params = BarrierParams(cflat[0], cflat[1], cflat[2], cflat[3])
    a = K + 1 + 2 * m + n  # TaskRows in ints: a position task on every arm has its hand at f[3k:3k + 3]
    plain = m == 3 * K
    for r in range(m):
        plain = plain and ints[a + K + 1 + r] == r % 3
    if it != -1 and plain:  # the plain step's frames (zo: z, o) and hands (f) give the chain points
        pw = c3[s + 9 : s + 10 + 4 * n + kp]
        vel = pw[4 * n + 1 :]
        for arm in range(K):
            _arm_points(chains.kind, dq, scratch.pts, zo[:n], zo[n : 2 * n], flat[12 : 12 + m], 3 * arm,
                        starts[arm], starts[arm + 1], arm, pw[2 * n : 3 * n], vel)  # fmt: skip
        p = _rows_of_points(starts, geom, params, dq, scratch, A, bvec, pair_out, vel)
    else:  # the kinematics of the plain step may not have run (−1), or its hands are not at f
        p = _barrier_rows(chains, geom, params, q, dq, scratch, A, bvec, pair_out, c3[s + 9 : s + 10 + 4 * n + kp],
                          c4[6:10], c4[10:14])  # fmt: skip
    cints[slot] = p
    if p == 0:
        cints[slot + 1] = 0
        for r in range(Q):
            mu_pair[r] = 0.0
        return it
    if it < 0:
        cints[slot + 1] = 0
        return _ROWS_FALLBACK if it != -1 else -1  # the plain QP is infeasible or needs Python: so does this one
    meets = True
    for r in range(p):
        ax = 0.0
        for j in range(n):
            ax += A[r, j] * x[j]
        meets = meets and ax <= bvec[r]
    o = 12
    eta = flat[o + 2 * m + 3 * n : o + 3 * m + 3 * n]
    if meets:  # the plain answer meets the rows: it solves the QP with them (μ = 0)
        for a in range(m):
            eta_rows[a] = eta[a]
        for r in range(Q):
            mu_pair[r] = 0.0
        cints[slot + 1] = 1
        return it
    warm = before != 0
    # after two steps solved with rows, their multipliers extrapolated linearly in t (at most twice
    # their spacing ahead, as the plain step's η): about one Newton iteration fewer
    ratio = 0.0
    if before == 2 and before2 == 2 and t > t_rows[0] > t_rows[1]:
        ratio = min((t - t_rows[0]) / (t_rows[0] - t_rows[1]), 2.0)
    for a in range(m):
        y[a] = eta_rows[a] + ratio * (eta_rows[a] - eta_prev[a]) if warm else eta[a]
    for r in range(p):
        u = pair_out[r]
        y[m + r] = mu_pair[u] + ratio * (mu_pair[u] - mu_prev[u]) if warm else 0.0
    yk = y[: m + p]
    work = RowsWork(G, g[: m + p], g_try[: m + p], step[: m + p], y_try[: m + p], free[: m + p], v,
                    cmats[2 * Q + 3 : 2 * Q + 3 + m + p])  # fmt: skip
    J = rows[9 : 9 + m]
    dvec = flat[o + m : o + m + n]
    h = flat[o + m + n : o + 2 * m + n]
    lo = flat[o + 2 * m + n : o + 2 * m + 2 * n]
    hi = flat[o + 2 * m + 2 * n : o + 2 * m + 3 * n]
    it_rows = dual_newton_rows_solve(rows[8], dvec, J, h, A[:p], bvec[:p], lo, hi, x, yk, _TOL, _MAX_ITER, work)
    for r in range(Q):
        mu_prev[r] = mu_pair[r]
        mu_pair[r] = 0.0
    if it_rows < 0:
        cints[slot + 1] = 0
        return _ROWS_FALLBACK
    for a in range(m):
        eta_prev[a] = eta_rows[a]
        eta_rows[a] = yk[a]
    for r in range(p):
        mu_pair[pair_out[r]] = yk[m + r]
    t_rows[1] = t_rows[0]
    t_rows[0] = t
    cints[slot + 1] = 2
    jb = o + 4 * m + 3 * n + 2 + G_blocks + n
    if flat[jb] != 0.0:  # the jerk window's previous command is the answer with the rows
        for j in range(n):
            flat[jb + 4 + n + j] = x[j]
    return it_rows


class AvoidingController(Controller):
    """:class:`ndso.Controller` whose QP also has the barrier rows of the pairs of ``model`` within reach.

    ``avoidance``: the barrier's margin, influence distance and gains (default
    :class:`AvoidanceSettings`); ``model``: the link capsules, obstacles and pairs (default:
    ``CollisionModel(task.system)``, the default pairs and link radius). Other arguments as
    :class:`ndso.Controller`. ``step(t, q, dq, out=...)`` as there; after each step
    ``last_rows`` is the number of barrier rows in its QP, ``last_status`` a
    :class:`ndso.solvers.SolveStatus` (SOLVED, INFEASIBLE, or the exact solver's status on a
    step it answered with the rows), ``last_violations`` what was given up, ``fallbacks`` the
    steps answered in Python. See the module docstring for how a
    step is computed, docs/collision.md for the barrier.
    """

    def __init__(self, task: Task, settings: SchemeSettings | None = None, avoidance: AvoidanceSettings | None = None,
                 model: CollisionModel | None = None, path_node_dt: float = 1e-4,
                 control_dt: float | None = None):  # fmt: skip
        super().__init__(task, settings, path_node_dt=path_node_dt, control_dt=control_dt)
        self.avoidance = AvoidanceSettings() if avoidance is None else avoidance
        if not isinstance(self.avoidance, AvoidanceSettings):
            raise ConfigError(f"avoidance must be AvoidanceSettings, got {type(self.avoidance).__name__}")
        self.model = CollisionModel(task.system) if model is None else model
        if self.model.system is not task.system:
            raise ConfigError("the collision model was built for another system; build it with "
                              "CollisionModel(task.system, ...)")  # fmt: skip
        self._pack()
        #: the last compiled solve's Newton iterations (the rows' when they bound), < 0 when it did not answer
        self.last_iterations = 0
        #: the rows or task rows the last step could not meet (an infeasible QP), largest first
        self.last_violations: tuple[Violation, ...] = ()

    @property
    def last_rows(self) -> int:
        """The number of barrier rows in the last step's QP."""
        return int(self._cints[self._slot])

    @property
    def last_rows_bound(self) -> bool:
        """True when the last step's rows were solved with (some row bound θ̈), not met by the plain θ̈."""
        return self.last_iterations >= 0 and int(self._cints[self._slot + 1]) == 2

    def _pack(self) -> None:
        g: Geometry = self.model.geometry
        n, m, K = self.n, self.m, self.n_arms
        L, O, Q = len(g.link_a), len(g.obs_kind), len(g.pair_kind)
        kp = n + K
        k = m + Q
        spheres = [o.bounding_sphere() for o in self.model.obstacles]
        centers = np.array([c for c, _ in spheres], float).reshape(-1, 3)
        radii = np.array([r for _, r in spheres], float)
        a = self.avoidance
        self._cints = np.concatenate([[L, O, Q], g.link_a, g.link_b, g.obs_kind, g.pair_kind, g.pair_i, g.pair_j,
                                      np.zeros(2 * Q + 3 + k)]).astype(np.int64)  # fmt: skip
        sizes = [int(v) for v in _float_layout(n, m, K, L, O, Q)]
        self._cbuf = np.zeros(sum(sizes))
        ends = np.cumsum([0, *sizes])
        part = [self._cbuf[ends[i] : ends[i + 1]] for i in range(len(sizes))]
        cflat = part[0]
        cflat[: 4 + L + O] = np.concatenate([[a.margin, a.influence, a.k1, a.k2], g.link_radius, radii])
        part[1].reshape(-1, 3)[2 * kp : 2 * kp + O] = centers
        part[4][:] = np.asarray(g.obs_data, dtype=float).ravel()
        cmats = part[2].reshape(-1, n)
        i = 3 + 2 * L + O + 3 * Q
        self._pair_out = self._cints[i + Q : i + 2 * Q]
        self._slot = i + 2 * Q
        f = 4 + L + O
        self._A = cmats[Q : 2 * Q]
        self._b = cflat[f + 3 * Q : f + 4 * Q]
        self._warm = cflat[f + 4 * Q : f + 5 * Q + m]  # μ per pair, η with rows
        self._names = self.model.pair_names
        self._rows_fallback = ExactQPSolver()

    def reset(self) -> None:
        """As :meth:`ndso.Controller.reset`, and the rows' warm start forgotten."""
        super().reset()
        self._warm[:] = 0.0
        self._cints[self._slot :] = 0
        self.last_iterations = 0
        self.last_violations = ()

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """θ̈ [rad/s²] (N,) at t [s], q [rad], dq [rad/s], with the barrier rows; ``out`` as in Controller.step."""
        if not isinstance(q, np.ndarray) or not isinstance(dq, np.ndarray):  # lists, tuples: as arrays
            q, dq = _as_vector("q", q), _as_vector("dq", dq)
        if q.shape != self._shape or dq.shape != self._shape:
            raise ShapeError(f"q and dq must have shape {self._shape}, got {q.shape} and {dq.shape}")
        if out is None:
            x = np.empty(self.n)
        elif out.shape != self._shape or (out.dtype is not _F64 and out.dtype != _F64):
            raise self._bad_out(out)
        else:
            x = out
        t = float(t)
        it = _avoid_step(t, q, dq, self._paths, self._rows, self._flat, self._zo, self._frames, self._ints, x,
                         self._cints, self._cbuf)  # fmt: skip
        self.last_iterations = it
        self.last_violations = ()
        if it >= 0:
            self.last_status = _SOLVED
        elif it == -3:
            self.last_status = SolveStatus.INFEASIBLE
        elif it == _ROWS_FALLBACK:
            self._fall_back_rows(x, self.last_rows)
        else:  # invalid input (the checks raise), or the plain step needs Python and there are no rows
            if not math.isfinite(t):
                raise ShapeError(f"t must be a finite time [s], got {t!r}")
            self._fall_back(q, dq, self._ref, x)
        return x

    def step_reference(self, *args, **kwargs) -> np.ndarray:
        """Not offered: the avoiding step takes its reference from the task's path (use :meth:`step`)."""
        raise ConfigError("AvoidingController takes its reference from the task's path: call step(t, q, dq)")

    def _fall_back_rows(self, x: np.ndarray, p: int) -> None:
        """The exact solver on this step's QP with its p rows (terms as the compiled step left them)."""
        idx = self._pair_out[:p]
        qp = QP(self._W, self._d.copy(), self._J.copy(), self._h.copy(), self._lo.copy(), self._hi.copy(),
                A=self._A[:p].copy(), b=self._b[:p].copy(), labels=tuple(self._names[k] for k in idx))  # fmt: skip
        sol = self._rows_fallback.solve(qp)
        self._eta[:] = 0.0  # the next step starts the dual iterations afresh, without extrapolation
        self._history[-2:] = -np.inf
        self._warm[:] = 0.0
        x[:] = sol.x
        if self._jerk[0] != 0.0:
            self._jerk[4 + self.n :] = sol.x  # the previous command of the next step's jerk window
        self.last_status = sol.status
        self.last_violations = sol.violations
        self.fallbacks += 1
