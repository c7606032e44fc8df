"""Compiled coupled simulation of the robot and the LVI-PDNN network (61)/(62).

State: θ, θ̇ (N,) and the network state u = [x; η] (N + M,). Each micro-step of length dt:

    terms of the QP at (θ, θ̇, t)            (scheme_kernels.qp_terms)
    u̇ from (61), plus γΔD e + ΔS for (62)   (scheme_kernels.network_field / perturbation_field)
    θ̈ = P_[ζ⁻, ζ⁺](x)                        (the network's x, kept inside the box)
    θ ← θ + dt θ̇ + dt²/2 θ̈,  θ̇ ← θ̇ + dt θ̈,  u ← u + dt u̇

i.e. explicit Euler for the network and exact integration of the robot over the micro-step
with θ̈ held. ``kin_every`` > 1 re-evaluates f, J, J̇ only every ``kin_every`` micro-steps (at θ_k, time t_k)
and in between uses the first-order expansions J ≈ J_k + (t − t_k) J̇_k and
f ≈ f_k + (J_k + ½ (t − t_k) J̇_k)(θ − θ_k), J̇ held (exact for ``kin_every`` = 1).
The path is sampled at uniform nodes and interpolated linearly between them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..robot.kernels import Chains, KinematicsScratch, multi_kinematics_into
from ..scheme.terms import network_field, perturbation_field, qp_terms

__all__ = ["network_run", "certify_feasible", "held_kinematics", "raise_stiffness", "path_at", "record_sample"]


@njit(cache=True)
def certify_feasible(x, J, h, lo, hi, starts):
    """True if projecting x onto {J x = h} (per arm, x + J_kᵀ(J_k J_kᵀ)⁻¹(h_k − J_k x)) lands in the box.

    A cheap sufficient test that the QP is feasible; False means "not certified", not infeasible.
    Allocation-free: the 3×3 system is solved by cofactors.
    """
    K = starts.shape[0] - 1
    for k in range(K):
        s = starts[k]
        e = starts[k + 1]
        R = 3 * k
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
def held_kinematics(
    a, alpha, d_dh, offset, bases, starts, q, dq, t, exact, f_k, J_k, Jd, q_kin, t_kin, J, f, rlo, rhi, zs, os_, Ts,
    tmps,
):  # fmt: skip
    """f and J at (q, dq) and time t [s] into ``f``, ``J``: exact, or expanded from the last exact ones.

    With ``exact`` the exact f, J, J̇ go to f_k, J_k, Jd, and (q, t) to q_kin, t_kin[0].
    Otherwise, τ = t − t_kin[0] after that evaluation, J ≈ J_k + τ J̇_k and
    f ≈ f_k + (J_k + ½τ J̇_k)(q − q_kin), J̇ held.
    """
    m = f.shape[0]
    n = q.shape[0]
    if exact:
        multi_kinematics_into(
            Chains(a, alpha, d_dh, offset, bases, starts), q, dq, f_k, J_k, Jd, KinematicsScratch(zs, os_, Ts, tmps)
        )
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


@njit(cache=True)
def raise_stiffness(J, starts, rlo, rhi, gamma, stiffness):
    """Raise ``stiffness[0]`` to γ(2 + ‖J_k‖_F²) over the arms k: a bound of the network's fastest rate."""
    for arm in range(starts.shape[0] - 1):
        fro = 0.0
        for r in range(3 * arm, 3 * arm + 3):
            for j in range(rlo[r], rhi[r]):
                fro += J[r, j] * J[r, j]
        stiffness[0] = max(stiffness[0], gamma * (2.0 + fro))


@njit(cache=True)
def path_at(t, node_dt, R, dR, ddR, rd, drd, ddrd):
    """r_d, ṙ_d, r̈_d at t [s], linearly interpolated between the path nodes (spacing node_dt)."""
    n_nodes = R.shape[0]
    u_node = t / node_dt
    k = int(u_node)
    if k > n_nodes - 2:
        k = n_nodes - 2
    w = u_node - k
    if w > 1.0:
        w = 1.0
    for r in range(R.shape[1]):
        rd[r] = (1.0 - w) * R[k, r] + w * R[k + 1, r]
        drd[r] = (1.0 - w) * dR[k, r] + w * dR[k + 1, r]
        ddrd[r] = (1.0 - w) * ddR[k, r] + w * ddR[k + 1, r]


@njit(cache=True)
def record_sample(
    ri, t, q, dq, acc, rd, J, h, lo, hi, err, crossed, starts, rlo, rhi, a, alpha, d_dh, offset, bases,
    f_exact, J_tmp, Jd_tmp, zs, os_, Ts, tmps,
    rec_t, rec_q, rec_dq, rec_ddq, rec_rd, rec_r, rec_lo, rec_hi, rec_res, rec_err, rec_crossed, rec_cert,
):  # fmt: skip
    """Write record ``ri``: state, θ̈, bounds, exact f(θ), task residual ‖J θ̈ − h‖, certificate."""
    n = q.shape[0]
    m = h.shape[0]
    rec_t[ri] = t
    multi_kinematics_into(
        Chains(a, alpha, d_dh, offset, bases, starts), q, dq, f_exact, J_tmp, Jd_tmp,
        KinematicsScratch(zs, os_, Ts, tmps),
    )  # fmt: skip
    res = 0.0
    for r in range(m):
        cx = 0.0
        for j in range(rlo[r], rhi[r]):
            cx += J[r, j] * acc[j]
        res += (cx - h[r]) ** 2
        rec_rd[ri, r] = rd[r]
        rec_r[ri, r] = f_exact[r]
    rec_res[ri] = np.sqrt(res)
    rec_cert[ri] = certify_feasible(acc, J, h, lo, hi, starts)
    rec_err[ri] = err
    rec_crossed[ri] = crossed
    for j in range(n):
        rec_q[ri, j] = q[j]
        rec_dq[ri, j] = dq[j]
        rec_ddq[ri, j] = acc[j]
        rec_lo[ri, j] = lo[j]
        rec_hi[ri, j] = hi[j]


@njit(cache=True)
def network_run(
    a, alpha, d_dh, offset, bases, starts,  # kinematics
    q, dq, x, eta, q_ref,  # state (updated in place)
    f_k, J_k, Jd, q_kin, t_kin, J,  # held kinematics (updated in place)
    i0, i1, last_chunk, dt, kin_every,  # micro-steps [i0, i1)
    node_dt, R, dR, ddR,  # path nodes
    alpha_s, beta_s, rho_p, rho_v, repetitive, limits, lam_v, lam_p, vartheta, brake, varpi,
    qmin, qmax, dqmin, dqmax, ddqmin, ddqmax,  # scheme (see scheme_args)
    W, w_diag, diag, rlo, rhi, clo, chi, gamma,
    perturbed, D_amp, D_idx, S_amp, S_idx,
    record_every, rec_t, rec_q, rec_dq, rec_ddq, rec_rd, rec_r, rec_lo, rec_hi, rec_res, rec_err, rec_crossed,
    rec_cert, stiffness, rec_idx,
):  # fmt: skip
    """Advance micro-steps i0 … i1−1 (time i·dt); record every ``record_every`` steps.

    Returns the next free record index. On the last chunk the state at i1 is recorded too.
    ``stiffness[0]`` is raised to the largest γ(2 + ‖J_k‖_F²) seen, an upper bound of the
    network's fastest rate; explicit Euler is stable while dt times it stays below 2.
    J_k, Jd and J must be zero outside their diagonal blocks (rows r, columns rlo[r]:rhi[r]).
    """
    n = q.shape[0]
    m = R.shape[1]
    f = np.empty(m)
    rd = np.empty(m)
    drd = np.empty(m)
    ddrd = np.empty(m)
    dvec = np.empty(n)
    h = np.empty(m)
    lo = np.empty(n)
    hi = np.empty(n)
    e_x = np.empty(n)
    e_eta = np.empty(m)
    dx = np.empty(n)
    deta = np.empty(m)
    acc = np.empty(n)
    waves = np.empty(12)
    f_exact = np.empty(m)
    J_tmp = np.zeros((m, n))
    Jd_tmp = np.zeros((m, n))
    zs = np.empty((n, 3))
    os_ = np.empty((n, 3))
    Ts = np.empty((4, 4))
    tmps = np.empty((4, 4))
    end = i1 + 1 if last_chunk else i1
    for i in range(i0, end):
        t = i * dt
        exact = i % kin_every == 0
        held_kinematics(
            a, alpha, d_dh, offset, bases, starts, q, dq, t, exact, f_k, J_k, Jd, q_kin, t_kin, J, f, rlo, rhi, zs,
            os_, Ts, tmps,
        )  # fmt: skip
        if exact:
            raise_stiffness(J_k, starts, rlo, rhi, gamma, stiffness)
        path_at(t, node_dt, R, dR, ddR, rd, drd, ddrd)
        crossed = qp_terms(
            q, dq, q_ref, f, J, Jd, rd, drd, ddrd, alpha_s, beta_s, rho_p, rho_v, repetitive, limits, lam_v, lam_p,
            vartheta, brake, varpi, qmin, qmax, dqmin, dqmax, ddqmin, ddqmax, dvec, h, lo, hi, rlo, rhi,
        )  # fmt: skip
        err = network_field(
            x, eta, W, w_diag, diag, J, rlo, rhi, clo, chi, dvec, h, lo, hi, varpi, gamma, e_x, e_eta, dx, deta
        )
        if perturbed:
            perturbation_field(t, gamma, e_x, e_eta, D_amp, D_idx, S_amp, S_idx, waves, dx, deta)
        for j in range(n):
            acc[j] = min(max(x[j], lo[j]), hi[j])
        if i % record_every == 0:
            record_sample(
                rec_idx, t, q, dq, acc, rd, J, h, lo, hi, err, crossed, starts, rlo, rhi, a, alpha, d_dh, offset,
                bases, f_exact, J_tmp, Jd_tmp, zs, os_, Ts, tmps, rec_t, rec_q, rec_dq, rec_ddq, rec_rd, rec_r,
                rec_lo, rec_hi, rec_res, rec_err, rec_crossed, rec_cert,
            )  # fmt: skip
            rec_idx += 1
        if i == i1:
            break
        half_dt2 = 0.5 * dt * dt
        for j in range(n):
            q[j] += dt * dq[j] + half_dt2 * acc[j]
            dq[j] += dt * acc[j]
            x[j] += dt * dx[j]
        for r in range(m):
            eta[r] += dt * deta[r]
    return rec_idx
