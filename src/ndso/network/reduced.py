"""The implicit network step of one unperturbed block solved on its task rows: two m × m Cholesky solves.

On a block of u = [x; y] (n_b joints x, m_b task multipliers y) whose LVI matrix is
M = [[I, −Eᵀ], [E, 0]] (W = I, E the block's rows of J) and whose gain is G = I + Mᵀ (no
perturbation), the step matrix K = I + hγ G A_S of :func:`ndso.network.implicit.implicit_network_step`
is block upper triangular while no multiplier is clamped (P: the joints free in the active set S):

    K = [[(1 + 2hγ) I + hγ EᵀE,  −2hγ P Eᵀ],
         [0,                      I + hγ E P Eᵀ]],
    r = [x̃ + hγ (2 c_x + Eᵀ c_y);  ỹ + hγ (c_y − E c_x)],

with ũ = u_hist + h ΔS and c_S = [c_x; c_y] as in the dense step. So y solves the m_b × m_b SPD
system (I + hγ E P Eᵀ) y = r_y, and x = (αI + hγ EᵀE)⁻¹ s with s = r_x + 2hγ P Eᵀ y and
α = 1 + 2hγ, by the Woodbury identity x = (s − Eᵀ ((α/hγ) I + EEᵀ)⁻¹ E s) / α — a second
m_b × m_b SPD solve. docs/equations.md ("The implicit step on a block") has the derivation.
The answer is the dense step's to round-off; a clamped multiplier (|η| at ϖ) or a system that is
not numerically positive definite is declined, for the dense step to take.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .._linalg import spd_solve_inplace
from .field import projection_side

__all__ = ["ReducedScratch", "reduced_scratch", "reduced_network_step"]


class ReducedScratch(NamedTuple):
    """Scratch of :func:`reduced_network_step` for blocks of up to nmax joints and mmax task rows.

    E (mmax, nmax); EEt, S, T (mmax, mmax); cx, s (nmax,); cy, ry, t (mmax,); act_new (nmax + mmax,) int.
    """

    E: np.ndarray
    EEt: np.ndarray
    S: np.ndarray
    T: np.ndarray
    cx: np.ndarray
    s: np.ndarray
    cy: np.ndarray
    ry: np.ndarray
    t: np.ndarray
    act_new: np.ndarray


@njit(cache=True)
def reduced_scratch(nmax, mmax):
    """A :class:`ReducedScratch` for blocks of up to nmax joints and mmax task rows."""
    return ReducedScratch(np.empty((mmax, nmax)), np.empty((mmax, mmax)), np.empty((mmax, mmax)),
                          np.empty((mmax, mmax)), np.empty(nmax), np.empty(nmax), np.empty(mmax), np.empty(mmax),
                          np.empty(mmax), np.empty(nmax + mmax, np.int64))  # fmt: skip


@njit(cache=True, _nrt=False)  # as ndso.network.coupled.held_kinematics
def reduced_network_step(u, u_hist, lvi, dS, h_step, gamma, idx, nx, L, act, scratch, max_sets):
    """The step of :func:`ndso.network.implicit.implicit_network_step` on block ``idx[:L]``, by its task rows.

    The block's first ``nx`` entries are joints, the rest task multipliers; its LVI matrix must be
    [[I, −Eᵀ], [E, 0]] (W = I on the block, as :func:`ndso.network.implicit.lvi_data_sparse`
    writes it) and there is no ΔD. ``lvi``: :class:`ndso.network.implicit.LVIData` at t + h;
    ``dS`` (N,) the additive perturbation; ``h_step`` [s] and ``gamma`` [1/s] as in the dense
    step; ``act``: the active-set guess on entry, the set at u⁺ on return; ``scratch``:
    :class:`ReducedScratch`. Returns (‖e(u⁺)‖∞ on the block, linear solves) as the dense step,
    or (inf, 0) — declined, u and ``act`` to be overwritten by the dense step — when a task
    multiplier is clamped or a solve is not numerically positive definite.
    """
    M, qv, ulo, uhi = lvi
    E, EEt, S, T, cx, s, cy, ry, t, act_new = scratch
    my = L - nx
    for r in range(my):
        if act[nx + r] != 0:
            return np.inf, 0
    h = h_step
    hg = h * gamma
    alpha = 1.0 + 2.0 * hg
    for r in range(my):
        i = idx[nx + r]
        cy[r] = -qv[i]
        for j in range(nx):
            E[r, j] = M[i, idx[j]]
    for r in range(my):
        for q in range(r + 1):
            acc = 0.0
            for j in range(nx):
                acc += E[r, j] * E[q, j]
            EEt[r, q] = acc
            EEt[q, r] = acc
    solves = 0
    err = 0.0
    for _ in range(max_sets):
        for j in range(nx):
            i = idx[j]
            cx[j] = -qv[i] if act[j] == 0 else (ulo[i] if act[j] < 0 else uhi[i])
        # y: (I + hγ E P Eᵀ) y = ỹ + hγ (c_y − E c_x)
        for r in range(my):
            i = idx[nx + r]
            acc = 0.0
            for j in range(nx):
                acc += E[r, j] * cx[j]
            ry[r] = u_hist[i] + h * dS[i] + hg * (cy[r] - acc)
            for q in range(my):
                S[r, q] = EEt[r, q]
                T[r, q] = EEt[r, q]
        for j in range(nx):
            if act[j] != 0:  # E P Eᵀ = EEᵀ less the clamped joints' columns
                for r in range(my):
                    for q in range(my):
                        S[r, q] -= E[r, j] * E[q, j]
        for r in range(my):
            for q in range(my):
                S[r, q] *= hg
            S[r, r] += 1.0
            T[r, r] += alpha / hg
        solves += 1
        if not spd_solve_inplace(S, ry, my):
            return np.inf, 0
        # x = (αI + hγ EᵀE)⁻¹ s, s = x̃ + hγ (2 c_x + Eᵀ c_y) + 2hγ P Eᵀ y, by Woodbury
        for j in range(nx):
            i = idx[j]
            ec = 0.0
            ey = 0.0
            for r in range(my):
                ec += E[r, j] * cy[r]
                ey += E[r, j] * ry[r]
            s[j] = u_hist[i] + h * dS[i] + hg * (2.0 * cx[j] + ec)
            if act[j] == 0:
                s[j] += 2.0 * hg * ey
        for r in range(my):
            acc = 0.0
            for j in range(nx):
                acc += E[r, j] * s[j]
            t[r] = acc
        if not spd_solve_inplace(T, t, my):
            return np.inf, 0
        for j in range(nx):
            acc = s[j]
            for r in range(my):
                acc -= E[r, j] * t[r]
            u[idx[j]] = acc / alpha
        for r in range(my):
            u[idx[nx + r]] = ry[r]
        # the active set at u⁺ and ‖e‖∞: (Mu)_j = x_j − (Eᵀy)_j, (Mu)_r = (Ex)_r
        err = 0.0
        for a in range(L):
            i = idx[a]
            acc = 0.0
            if a < nx:
                acc = u[i]
                for r in range(my):
                    acc -= E[r, a] * ry[r]
            else:
                for j in range(nx):
                    acc += E[a - nx, j] * u[idx[j]]
            act_new[a], e = projection_side(u[i] - acc - qv[i], u[i], ulo[i], uhi[i])
            err = max(err, abs(e))
        same = True
        for a in range(L):
            if act_new[a] != act[a]:
                same = False
            act[a] = act_new[a]
        if same:
            return err, solves
        for r in range(my):
            if act[nx + r] != 0:
                return np.inf, 0
    return err, solves + 1
