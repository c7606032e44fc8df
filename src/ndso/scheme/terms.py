"""Compiled pieces of the NDSO scheme: the QP terms (56)–(58) and the LVI-PDNN field (61)/(62).

Arrays in, arrays out, no allocation of Python objects: these run at every micro-step of
the network simulation and at every control step of the sampled-data loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["qp_terms", "network_field", "perturbation_field", "structure"]


@njit(cache=True)
def qp_terms(
    q,
    dq,
    q_ref,
    f,
    J,
    Jd,
    rd,
    drd,
    ddrd,
    alpha,
    beta,
    rho_p,
    rho_v,
    repetitive,
    limits,
    lam_v,
    lam_p,
    vartheta,
    brake,
    varpi,
    qmin,
    qmax,
    dqmin,
    dqmax,
    ddqmin,
    ddqmax,
    d_out,
    h_out,
    lo_out,
    hi_out,
    rlo,
    rhi,
):
    """Fill the QP vectors of the NDSO scheme at state (q, dq) and path sample (rd, drd, ddrd).

    d = (α+β) q̇ + αβ (q − q_ref) if ``repetitive`` else 0                     (30)
    h = r̈_d − J̇ q̇ + ρ_v (ṙ_d − J q̇) + ρ_p (r_d − f)                          (48)/(49)
    ζ⁻ = max{θ̈⁻, λ_v(θ̇⁻ − θ̇), λ_p(θ⁻ + ϑ − θ)},  ζ⁺ = min{θ̈⁺, λ_v(θ̇⁺ − θ̇), λ_p(θ⁺ − ϑ − θ)}
    (§3.1) if ``limits`` else ±ϖ. With ``brake`` = a_b > 0 [rad/s²] (ndso's extension; 0 gives the
    paper's conversion exactly) each side also gets the braking bound λ_v(v_b − θ̇), where
    v_b = ±√(2 a_b D) is the speed from which the joint can still stop with deceleration a_b
    within the distance D to its critical area (negative D: move back out).
    Where the converted bounds cross (ζ⁻ > ζ⁺) both are set to
    their midpoint clipped to [θ̈⁻, θ̈⁺]; the return value counts such joints. Row r of J and
    J̇ is read only in columns rlo[r]:rhi[r] (see :func:`structure`).
    """
    n = q.shape[0]
    m = rd.shape[0]
    ab = alpha * beta
    apb = alpha + beta
    for i in range(n):
        d_out[i] = apb * dq[i] + ab * (q[i] - q_ref[i]) if repetitive else 0.0
    for r in range(m):
        jdq = 0.0
        jddq = 0.0
        for i in range(rlo[r], rhi[r]):
            jdq += J[r, i] * dq[i]
            jddq += Jd[r, i] * dq[i]
        h_out[r] = ddrd[r] - jddq + rho_v * (drd[r] - jdq) + rho_p * (rd[r] - f[r])
    crossed = 0
    for i in range(n):
        if limits:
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


@njit(cache=True)
def network_field(
    x, eta, W, w_diag, diag, C, rlo, rhi, clo, chi, d, h, lo, hi, varpi, gamma, e_x, e_eta, dx_out, deta_out
):
    """LVI-PDNN vector field (61): u̇ = γ (I + Mᵀ)(P_Ω(u − (Mu + q)) − u).

    With u = [x; η], M = [[W, −Cᵀ], [C, 0]], q = [d; −h], Ω = {lo ≤ x ≤ hi, |η| ≤ ϖ}.
    Writes the projection error e = P_Ω(u − (Mu + q)) − u into (e_x, e_eta) and u̇ into
    (dx_out, deta_out). Returns ‖e‖∞, the network's distance from equilibrium.

    Sparsity: row r of C is non-zero only in columns rlo[r]:rhi[r] and column i only in rows
    clo[i]:chi[i] (block-diagonal J); if ``diag``, W = diag(w_diag) and W is not read.
    """
    n = x.shape[0]
    m = eta.shape[0]
    err = 0.0
    for i in range(n):
        if diag:
            mu = w_diag[i] * x[i]
        else:
            mu = 0.0
            for j in range(n):
                mu += W[i, j] * x[j]
        for r in range(clo[i], chi[i]):
            mu -= C[r, i] * eta[r]
        v = x[i] - (mu + d[i])
        v = min(max(v, lo[i]), hi[i])
        e_x[i] = v - x[i]
        err = max(err, abs(e_x[i]))
    for r in range(m):
        cx = 0.0
        for i in range(rlo[r], rhi[r]):
            cx += C[r, i] * x[i]
        v = eta[r] - (cx - h[r])
        v = min(max(v, -varpi), varpi)
        e_eta[r] = v - eta[r]
        err = max(err, abs(e_eta[r]))
    # (I + Mᵀ) e with Mᵀ = [[Wᵀ, Cᵀ], [−C, 0]]
    for i in range(n):
        if diag:
            s = e_x[i] * (1.0 + w_diag[i])
        else:
            s = e_x[i]
            for j in range(n):
                s += W[j, i] * e_x[j]
        for r in range(clo[i], chi[i]):
            s += C[r, i] * e_eta[r]
        dx_out[i] = gamma * s
    for r in range(m):
        s = e_eta[r]
        for i in range(rlo[r], rhi[r]):
            s -= C[r, i] * e_x[i]
        deta_out[r] = gamma * s
    return err


def structure(W: np.ndarray, C: np.ndarray, starts: np.ndarray | None = None) -> tuple:
    """``(w_diag, diag, rlo, rhi, clo, chi)`` for :func:`network_field` and :func:`qp_terms`.

    With ``starts`` (K+1,), C is taken as block-diagonal with 3 rows per block; otherwise dense.
    """
    m, n = C.shape
    diag = bool(np.count_nonzero(W - np.diag(np.diag(W))) == 0)
    if starts is None:
        rlo, rhi = np.zeros(m, np.int64), np.full(m, n, np.int64)
        clo, chi = np.zeros(n, np.int64), np.full(n, m, np.int64)
    else:
        st = np.asarray(starts, np.int64)
        rlo, rhi = np.repeat(st[:-1], 3), np.repeat(st[1:], 3)
        arm_of = np.repeat(np.arange(len(st) - 1), np.diff(st))
        clo, chi = 3 * arm_of, 3 * arm_of + 3
    return np.diag(W).copy(), diag, rlo, rhi, clo.astype(np.int64), chi.astype(np.int64)


@njit(cache=True)
def perturbation_field(t, gamma, e_x, e_eta, D_amp, D_idx, S_amp, S_idx, waves, dx_out, deta_out):
    """Add the perturbation of (62): γ ΔD(t) e + ΔS(t), entries from (64).

    Each entry is 0.1·v_a·(v_c sin(v_b t) + (1 − v_c) cos(v_b t)); ``D_amp``/``S_amp`` hold 0.1·v_a and
    ``D_idx``/``S_idx`` the index of the entry's wave in ``waves`` (12,), which this function fills
    with sin(k t) at k and cos(k t) at 6 + k, k = 1..5 (see ``Perturbation.arrays``).
    """
    n = e_x.shape[0]
    m = e_eta.shape[0]
    L = n + m
    for k in range(1, 6):
        waves[k] = np.sin(k * t)
        waves[6 + k] = np.cos(k * t)
    for a in range(L):
        s = 0.0
        for b in range(n):
            s += D_amp[a, b] * waves[D_idx[a, b]] * e_x[b]
        for b in range(m):
            s += D_amp[a, n + b] * waves[D_idx[a, n + b]] * e_eta[b]
        add = gamma * s + S_amp[a] * waves[S_idx[a]]
        if a < n:
            dx_out[a] += add
        else:
            deta_out[a - n] += add
