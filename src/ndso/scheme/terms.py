"""Compiled terms of the NDSO scheme's QP (56)–(58) at one state: b (30), r̈_af (48)/(49), ζ± (§3.1).

The compiled kernels take their inputs in named bundles (:class:`SchemeParams`,
:class:`Reference`, :class:`Sparsity`, :class:`QPTerms`): Numba compiles NamedTuples of
arrays and scalars like plain arguments, and a call reads like its maths. The equations are
in ``docs/equations.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..exceptions import ShapeError
from ..robot.kernels import TaskRows, task_rows

__all__ = ["SchemeParams", "Reference", "Sparsity", "QPTerms", "qp_terms", "qp_terms_buffers", "structure"]


class SchemeParams(NamedTuple):
    """The scheme's constants as the kernels take them (built by :func:`ndso.scheme.scheme_params`).

    alpha, beta [1/s] (30); rho_p [1/s²], rho_v [1/s] (48) (zero when feedback is off);
    repetitive, limits: Table 2's switches; lambda_v [1/s], lambda_p [1/s²], vartheta [rad],
    brake [rad/s²]: the limit conversion (§3.1) and ndso's braking bound; varpi: ϖ;
    q_ref (N,) θ(0) [rad]; the limit vectors (N,) θ± [rad], θ̇± [rad/s], θ̈± [rad/s²].
    """

    alpha: float
    beta: float
    rho_p: float
    rho_v: float
    repetitive: bool
    limits: bool
    lambda_v: float
    lambda_p: float
    vartheta: float
    brake: float
    varpi: float
    q_ref: np.ndarray
    angle_lower: np.ndarray
    angle_upper: np.ndarray
    velocity_lower: np.ndarray
    velocity_upper: np.ndarray
    acceleration_lower: np.ndarray
    acceleration_upper: np.ndarray


class Reference(NamedTuple):
    """The desired path at one instant: r_d [m], ṙ_d [m/s], r̈_d [m/s²] (M,)."""

    rd: np.ndarray
    drd: np.ndarray
    ddrd: np.ndarray


class Sparsity(NamedTuple):
    """Where C = blockdiag(J_k) and W are non-zero, and the task layout (built by :func:`structure`).

    Row r of C is non-zero only in columns rlo[r]:rhi[r], column i only in rows clo[i]:chi[i];
    if ``diag``, W = diag(w_diag) and W itself is not read. ``tstarts`` … ``gtstarts``: the
    fields of :class:`ndso.robot.kernels.TaskRows` (the task layout).
    """

    w_diag: np.ndarray
    diag: bool
    rlo: np.ndarray
    rhi: np.ndarray
    clo: np.ndarray
    chi: np.ndarray
    tstarts: np.ndarray
    axis: np.ndarray
    partner: np.ndarray
    rel: np.ndarray
    gstarts: np.ndarray
    gtstarts: np.ndarray


class QPTerms(NamedTuple):
    """The state-dependent vectors of the QP: d = b (N,), h = r̈_af (M,), the box ζ⁻, ζ⁺ (N,)."""

    d: np.ndarray
    h: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


@njit(cache=True)
def qp_terms_buffers(n, m):
    """An uninitialised :class:`QPTerms` for n joints and m task rows."""
    return QPTerms(np.empty(n), np.empty(m), np.empty(n), np.empty(n))


@njit(cache=True, _nrt=False)  # as ndso.network.coupled.held_kinematics
def qp_terms(q, dq, f, J, Jd, ref, scheme, rows, out):
    """Fill ``out`` (:class:`QPTerms`) at state (q [rad], dq [rad/s]) and path sample ``ref``.

    f (M,), J, Jd (M, N): the kinematics at the state; ``scheme``: :class:`SchemeParams`;
    ``rows``: :class:`Sparsity` (only rlo, rhi are read).

    d = (α+β) q̇ + αβ (q − q_ref) if ``repetitive`` else 0                     (30)
    h = r̈_d − J̇ q̇ + ρ_v (ṙ_d − J q̇) + ρ_p (r_d − f)                          (48)/(49)
    ζ⁻ = max{θ̈⁻, λ_v(θ̇⁻ − θ̇), λ_p(θ⁻ + ϑ − θ)},  ζ⁺ = min{θ̈⁺, λ_v(θ̇⁺ − θ̇), λ_p(θ⁺ − ϑ − θ)}
    (§3.1) if ``limits`` else ±ϖ. With ``brake`` = a_b > 0 [rad/s²] (ndso's extension; 0 gives the
    paper's conversion exactly) each side also gets the braking bound λ_v(v_b − θ̇), where
    v_b = ±√(2 a_b D) is the speed from which the joint can still stop with deceleration a_b
    within the distance D to its critical area (negative D: move back out).
    Where the converted bounds cross (ζ⁻ > ζ⁺) both are set to
    their midpoint clipped to [θ̈⁻, θ̈⁺]; the return value counts such joints. Row r of J and
    J̇ is read only in columns rlo[r]:rhi[r]. On orientation rows r_d = 0 and f = −e_R (see
    :func:`ndso.robot.kernels.task_kinematics_into`), so the same formula is the pose form
    h_ω = ω̇_d − J̇_ω θ̇ + ρ_v(ω_d − J_ω θ̇) + ρ_p e_R.
    """
    n = q.shape[0]
    rd, drd, ddrd = ref.rd, ref.drd, ref.ddrd
    m = rd.shape[0]
    s = scheme
    alpha, beta, rho_p, rho_v, brake = s.alpha, s.beta, s.rho_p, s.rho_v, s.brake
    lam_v, lam_p, vartheta, varpi = s.lambda_v, s.lambda_p, s.vartheta, s.varpi
    q_ref = s.q_ref
    qmin, qmax, dqmin, dqmax = s.angle_lower, s.angle_upper, s.velocity_lower, s.velocity_upper
    ddqmin, ddqmax = s.acceleration_lower, s.acceleration_upper
    rlo, rhi = rows.rlo, rows.rhi
    d_out, h_out, lo_out, hi_out = out.d, out.h, out.lower, out.upper
    ab = alpha * beta
    apb = alpha + beta
    for i in range(n):
        d_out[i] = apb * dq[i] + ab * (q[i] - q_ref[i]) if s.repetitive else 0.0
    for r in range(m):
        jdq = 0.0
        jddq = 0.0
        for i in range(rlo[r], rhi[r]):
            jdq += J[r, i] * dq[i]
            jddq += Jd[r, i] * dq[i]
        h_out[r] = ddrd[r] - jddq + rho_v * (drd[r] - jdq) + rho_p * (rd[r] - f[r])
    crossed = 0
    for i in range(n):
        if s.limits:
            lo = max(ddqmin[i], max(lam_v * (dqmin[i] - dq[i]), lam_p * (qmin[i] + vartheta - q[i])))
            hi = min(ddqmax[i], min(lam_v * (dqmax[i] - dq[i]), lam_p * (qmax[i] - vartheta - q[i])))
            if brake > 0.0:
                # the braking bound can only bind when v_b < θ̇ + θ̈⁺/λ_v: test that before the sqrt
                gap_hi = qmax[i] - vartheta - q[i]
                reach = dq[i] + ddqmax[i] / lam_v
                if gap_hi <= 0.0 or (reach > 0.0 and 2.0 * brake * gap_hi < reach * reach):
                    v_hi = np.sqrt(2.0 * brake * gap_hi) if gap_hi > 0.0 else -np.sqrt(-2.0 * brake * gap_hi)
                    hi = min(hi, lam_v * (v_hi - dq[i]))
                gap_lo = q[i] - (qmin[i] + vartheta)
                reach = -dq[i] - ddqmin[i] / lam_v
                if gap_lo <= 0.0 or (reach > 0.0 and 2.0 * brake * gap_lo < reach * reach):
                    v_lo = -np.sqrt(2.0 * brake * gap_lo) if gap_lo > 0.0 else np.sqrt(-2.0 * brake * gap_lo)
                    lo = max(lo, lam_v * (v_lo - dq[i]))
            if lo > hi:
                mid = min(max(0.5 * (lo + hi), ddqmin[i]), ddqmax[i])
                lo = mid
                hi = mid
                crossed += 1
            lo_out[i] = lo
            hi_out[i] = hi
        else:
            lo_out[i] = -varpi
            hi_out[i] = varpi
    return crossed



def structure(W: np.ndarray, C: np.ndarray, starts: np.ndarray | None = None, rows: TaskRows | None = None) -> Sparsity:
    """The :class:`Sparsity` of W and C = blockdiag(J_k).

    With ``starts`` (K+1,) (the arms' first joints), C is block-diagonal: arm k's task rows
    ``rows`` (:class:`ndso.robot.kernels.TaskRows`; None: 3 position rows per arm) touch only
    its own columns. Without ``starts`` C is taken as dense (one block).
    """
    m, n = C.shape
    diag = bool(np.count_nonzero(W - np.diag(np.diag(W))) == 0)
    if starts is None:
        rlo, rhi = np.zeros(m, np.int64), np.full(m, n, np.int64)
        clo, chi = np.zeros(n, np.int64), np.full(n, m, np.int64)
        rows = task_rows(np.array([0, n]), [np.zeros(m, np.int64)])
    else:
        st = np.asarray(starts, np.int64)
        K = len(st) - 1
        if rows is None:
            rows = task_rows(st, [(0, 1, 2)] * K)
        tst, axis = np.asarray(rows.tstarts, np.int64), np.asarray(rows.axis, np.int64)
        if tst.shape != (K + 1,) or tst[-1] != m or axis.shape != (m,):
            raise ShapeError(
                f"C has {m} rows but the task layout has {int(tst[-1])} rows over {len(tst) - 1} arms "
                f"({K} arms in starts); pass the system's task rows (MultiArm.rows)"
            )
        arm_of_row = np.repeat(np.arange(K), np.diff(tst))
        first = np.where(axis >= 6, np.asarray(rows.partner)[arm_of_row], arm_of_row)  # relative rows: from the partner
        rlo, rhi = st[first], st[arm_of_row + 1]
        gst, gtst = np.asarray(rows.gstarts), np.asarray(rows.gtstarts)
        group_of = np.repeat(np.arange(len(gst) - 1), np.diff(gst))
        clo, chi = gtst[group_of], gtst[group_of + 1]
    return Sparsity(np.diag(W).copy(), diag, rlo.astype(np.int64), rhi.astype(np.int64), clo.astype(np.int64),
                    chi.astype(np.int64), *(np.asarray(x).copy() for x in rows))  # fmt: skip
