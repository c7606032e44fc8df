"""The robot's side of the coupled robot + network simulation, shared by both integrators.

Held kinematics (f, J, J̇ evaluated exactly every few steps and expanded to first order in
between), the sampled path, the step range of a chunk, and the recorder of the time series.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .._linalg import spd_solve_inplace
from ..robot.kernels import PoseScratch, pose_scratch, task_kinematics_into

__all__ = [
    "HeldKinematics",
    "held_kinematics_buffers",
    "held_kinematics",
    "PathTable",
    "path_at",
    "StepRange",
    "Recorder",
    "RecordScratch",
    "record_scratch",
    "record_sample",
    "certify_feasible",
    "raise_stiffness",
]


class HeldKinematics(NamedTuple):
    """Kinematics held between exact evaluations.

    f_k (M,), J_k, Jd (M, N): exact f, J, J̇ at (q_kin (N,), t_kin[0] [s]); J (M, N), f (M,):
    the current (expanded) Jacobian and position. The J arrays are zero outside their diagonal
    blocks.
    """

    f_k: np.ndarray
    J_k: np.ndarray
    Jd: np.ndarray
    q_kin: np.ndarray
    t_kin: np.ndarray
    J: np.ndarray
    f: np.ndarray


def held_kinematics_buffers(q: np.ndarray, m: int) -> HeldKinematics:
    """Fresh :class:`HeldKinematics` for the stacked state q (N,) and M = m task rows."""
    n = q.shape[0]
    return HeldKinematics(np.empty(m), np.zeros((m, n)), np.zeros((m, n)), q.copy(), np.zeros(1), np.zeros((m, n)),
                          np.empty(m))  # fmt: skip


class PathTable(NamedTuple):
    """r_d, ṙ_d, r̈_d sampled at nodes k·node_dt [s]: R, dR, ddR (nodes, M); Q (nodes, K, 4) the desired orientations."""

    node_dt: float
    R: np.ndarray
    dR: np.ndarray
    ddR: np.ndarray
    Q: np.ndarray


class StepRange(NamedTuple):
    """A chunk of steps: i0 … i1−1 of length dt [s] (time i·dt).

    ``last_chunk``: also record the state at i1; ``kin_every``: steps between exact kinematics
    evaluations.
    """

    i0: int
    i1: int
    last_chunk: bool
    dt: float
    kin_every: int


class Recorder(NamedTuple):
    """The recorded series (one row per sample, every ``every`` steps), see ``SimulationResult``.

    t (k,); q, dq, ddq, lower, upper (k, N); rd, r (k, M); residual ‖Cθ̈ − h‖, solver_error
    (the network's ‖e‖∞) (k,); crossed (k,) int; certified (k,) bool.
    """

    every: int
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    rd: np.ndarray
    r: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    residual: np.ndarray
    solver_error: np.ndarray
    crossed: np.ndarray
    certified: np.ndarray


class RecordScratch(NamedTuple):
    """Scratch of :func:`record_sample`.

    Exact f (M,), J, J̇ (M, N, zero off the blocks), the kinematics' own scratch and the
    certificate's G (12, 12), y (12,) (:func:`certify_feasible`).
    """

    f: np.ndarray
    J: np.ndarray
    Jd: np.ndarray
    kin: PoseScratch
    G: np.ndarray
    y: np.ndarray


@njit(cache=True)
def record_scratch(n, m, k):
    """A :class:`RecordScratch` for N = n joints, M = m task rows and k arms."""
    return RecordScratch(np.empty(m), np.zeros((m, n)), np.zeros((m, n)), pose_scratch(n, k), np.empty((12, 12)),
                         np.empty(12))  # fmt: skip


# _nrt=False stated: allocates nothing and returns no array; the network's steps (compiled without
# reference counting) call it, so its build is the same whichever caller compiles it first
@njit(cache=True, _nrt=False)
def held_kinematics(chains, q, dq, t, exact, held, rows, quat_d, scratch):
    """f and J at (q, dq) and time t [s] into ``held.f``, ``held.J``: exact, or expanded.

    With ``exact`` the exact f, J, J̇ go to held.f_k, held.J_k, held.Jd, and (q, t) to
    held.q_kin, held.t_kin[0]. Otherwise, with τ = t − t_kin[0], J ≈ J_k + τ J̇_k and
    f ≈ f_k + (J_k + ½τ J̇_k)(q − q_kin), J̇ held (pose tasks are refused with kin_every > 1:
    their orientation rows also move with R_d). ``rows``: the task layout and the rows' column
    ranges (:class:`ndso.scheme.terms.Sparsity`); ``quat_d`` (K, 4): the desired orientations
    at t; ``scratch``: :class:`ndso.robot.kernels.PoseScratch`.
    """
    f_k, J_k, Jd, q_kin, t_kin, J, f = held
    rlo, rhi = rows.rlo, rows.rhi
    m = f.shape[0]
    n = q.shape[0]
    if exact:
        task_kinematics_into(chains, rows, q, dq, quat_d, f_k, J_k, Jd, scratch)
        for j in range(n):
            q_kin[j] = q[j]
        t_kin[0] = t
        for r in range(m):
            f[r] = f_k[r]
            for j in range(rlo[r], rhi[r]):
                J[r, j] = J_k[r, j]
    else:
        tau = t - t_kin[0]
        for r in range(m):
            s = f_k[r]
            for j in range(rlo[r], rhi[r]):
                J[r, j] = J_k[r, j] + tau * Jd[r, j]
                s += (J_k[r, j] + 0.5 * tau * Jd[r, j]) * (q[j] - q_kin[j])
            f[r] = s


@njit(cache=True, _nrt=False)  # as held_kinematics
def path_at(t, path, ref, quat_d):
    """Write r_d, ṙ_d, r̈_d at t [s] into ``ref`` (:class:`ndso.scheme.terms.Reference`), R_d into quat_d (K, 4).

    Linearly interpolated between the nodes of ``path`` (:class:`PathTable`); the quaternions
    too, then normalised (nlerp: within O((ω node_dt)³) of slerp between adjacent nodes).
    """
    R, dR, ddR = path.R, path.dR, path.ddR
    n_nodes = R.shape[0]
    u_node = t / path.node_dt
    k = int(u_node)
    if k > n_nodes - 2:
        k = n_nodes - 2
    w = u_node - k
    if w > 1.0:
        w = 1.0
    for r in range(R.shape[1]):
        ref.rd[r] = (1.0 - w) * R[k, r] + w * R[k + 1, r]
        ref.drd[r] = (1.0 - w) * dR[k, r] + w * dR[k + 1, r]
        ref.ddrd[r] = (1.0 - w) * ddR[k, r] + w * ddR[k + 1, r]
    Q = path.Q
    for a in range(Q.shape[1]):
        nrm = 0.0
        for c in range(4):
            v = (1.0 - w) * Q[k, a, c] + w * Q[k + 1, a, c]
            quat_d[a, c] = v
            nrm += v * v
        nrm = np.sqrt(nrm)
        for c in range(4):
            quat_d[a, c] /= nrm


@njit(cache=True)
def certify_feasible(x, J, h, lo, hi, starts, tstarts, G, y):
    """True if projecting x onto {J x = h} (per arm, x + J_kᵀ(J_k J_kᵀ)⁻¹(h_k − J_k x)) lands in the box.

    A cheap sufficient test that the QP is feasible; False means "not certified", not infeasible.
    Block k (an arm, or an arm with its partner) owns joints starts[k]:starts[k+1] and task rows
    tstarts[k]:tstarts[k+1] (at most 12). 3-row arms are solved by cofactors, others by a small
    Cholesky in the scratch G (12, 12), y (12,).
    """
    K = starts.shape[0] - 1
    for k in range(K):
        s = starts[k]
        e = starts[k + 1]
        R = tstarts[k]
        mk = tstarts[k + 1] - R
        if mk != 3:
            for a in range(mk):
                y[a] = h[R + a]
                for j in range(s, e):
                    y[a] -= J[R + a, j] * x[j]
                for b in range(a + 1):
                    g = 0.0
                    for j in range(s, e):
                        g += J[R + a, j] * J[R + b, j]
                    G[a, b] = g
                    G[b, a] = g
            if not spd_solve_inplace(G, y, mk):
                return False
            for j in range(s, e):
                xc = x[j]
                for a in range(mk):
                    xc += J[R + a, j] * y[a]
                if xc < lo[j] - 1e-12 or xc > hi[j] + 1e-12:
                    return False
            continue
        r0 = h[R]
        r1 = h[R + 1]
        r2 = h[R + 2]
        g00 = g01 = g02 = g11 = g12 = g22 = 0.0
        for j in range(s, e):
            c0 = J[R, j]
            c1 = J[R + 1, j]
            c2 = J[R + 2, j]
            r0 -= c0 * x[j]
            r1 -= c1 * x[j]
            r2 -= c2 * x[j]
            g00 += c0 * c0
            g01 += c0 * c1
            g02 += c0 * c2
            g11 += c1 * c1
            g12 += c1 * c2
            g22 += c2 * c2
        A = g11 * g22 - g12 * g12
        B = g02 * g12 - g01 * g22
        Cc = g01 * g12 - g02 * g11
        det = g00 * A + g01 * B + g02 * Cc
        if abs(det) <= 1e-14 * (abs(g00 * g11 * g22) + 1e-300):
            return False
        y0 = (A * r0 + B * r1 + Cc * r2) / det
        y1 = (B * r0 + (g00 * g22 - g02 * g02) * r1 + (g01 * g02 - g00 * g12) * r2) / det
        y2 = (Cc * r0 + (g01 * g02 - g00 * g12) * r1 + (g00 * g11 - g01 * g01) * r2) / det
        for j in range(s, e):
            xc = x[j] + J[R, j] * y0 + J[R + 1, j] * y1 + J[R + 2, j] * y2
            if xc < lo[j] - 1e-12 or xc > hi[j] + 1e-12:
                return False
    return True


@njit(cache=True)
def raise_stiffness(J, starts, rows, gamma, stiffness):
    """Raise ``stiffness[0]`` to γ(2 + ‖J_k‖_F²) over the blocks k of J: a bound of the network's fastest rate."""
    for arm in range(rows.gstarts.shape[0] - 1):
        fro = 0.0
        for r in range(rows.gtstarts[arm], rows.gtstarts[arm + 1]):
            for j in range(rows.rlo[r], rows.rhi[r]):
                fro += J[r, j] * J[r, j]
        stiffness[0] = max(stiffness[0], gamma * (2.0 + fro))


@njit(cache=True, _nrt=False)  # as held_kinematics
def record_sample(rec, ri, t, q, dq, acc, ref, J, terms, err, crossed, chains, rows, quat_d, scratch):
    """Write sample ``ri`` of ``rec`` (:class:`Recorder`) at time t [s].

    The sample is the state, θ̈ = acc, the box, the exact f(θ), the task residual ‖J θ̈ − h‖ and
    the feasibility certificate.

    ``ref``: the path sample (only r_d is recorded); ``terms``: the QP's
    :class:`ndso.scheme.terms.QPTerms`; ``err``: the network's ‖e‖∞; ``rows``:
    :class:`ndso.scheme.terms.Sparsity`; ``quat_d`` (K, 4): R_d at t; ``scratch``:
    :class:`RecordScratch`.
    """
    n = q.shape[0]
    h = terms.h
    m = h.shape[0]
    rec.t[ri] = t
    task_kinematics_into(chains, rows, q, dq, quat_d, scratch.f, scratch.J, scratch.Jd, scratch.kin)
    res = 0.0
    for r in range(m):
        cx = 0.0
        for j in range(rows.rlo[r], rows.rhi[r]):
            cx += J[r, j] * acc[j]
        res += (cx - h[r]) ** 2
        rec.rd[ri, r] = ref.rd[r]
        rec.r[ri, r] = scratch.f[r]
    rec.residual[ri] = np.sqrt(res)
    rec.certified[ri] = certify_feasible(acc, J, h, terms.lower, terms.upper, rows.gstarts, rows.gtstarts, scratch.G,
                                          scratch.y)  # fmt: skip
    rec.solver_error[ri] = err
    rec.crossed[ri] = crossed
    for j in range(n):
        rec.q[ri, j] = q[j]
        rec.dq[ri, j] = dq[j]
        rec.ddq[ri, j] = acc[j]
        rec.lower[ri, j] = terms.lower[j]
        rec.upper[ri, j] = terms.upper[j]
