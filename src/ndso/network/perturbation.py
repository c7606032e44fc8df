"""The perturbation ΔD(t), ΔS(t) of the perturbed network (62), entries drawn as in (64).

Each entry is 0.1·v_a·(v_c sin(v_b t) + (1 − v_c) cos(v_b t)) with v_a ∈ {−5..5},
v_b ∈ {1..5}, v_c ∈ {0, 1} drawn once per entry. The kernels read it as a
:class:`PerturbationTable`: the amplitude 0.1·v_a of each entry and the index of its wave in a
table of 12 values filled once per instant by :func:`fill_waves`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["Perturbation", "PerturbationTable", "perturbation_table", "fill_waves", "perturbation_field",
           "perturbation_matrices_into"]  # fmt: skip

#: Length of the wave table: sin(k t) at k and cos(k t) at 6 + k, k = 1..5 (entries 0 and 6 unused).
N_WAVES = 12


class Perturbation:
    """ΔD (L×L) and ΔS (L) of (62), entries 0.1·v_a (v_c sin(v_b t) + (1 − v_c) cos(v_b t)) (64).

    v_a ∈ {−5..5}, v_b ∈ {1..5}, v_c ∈ {0, 1}, drawn once per entry, uniformly, from
    ``numpy.random.default_rng(seed)`` in the order D_amp, D_freq, D_sin, S_amp, S_freq,
    S_sin: the same seed gives the same perturbation.
    """

    def __init__(self, size: int, seed: int):
        rng = np.random.default_rng(seed)
        self.seed = int(seed)
        self.D_amp = rng.integers(-5, 6, (size, size)).astype(np.float64)
        self.D_freq = rng.integers(1, 6, (size, size)).astype(np.int64)
        self.D_sin = rng.integers(0, 2, (size, size)).astype(np.int64)
        self.S_amp = rng.integers(-5, 6, size).astype(np.float64)
        self.S_freq = rng.integers(1, 6, size).astype(np.int64)
        self.S_sin = rng.integers(0, 2, size).astype(np.int64)

    def matrices(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ΔD(t), ΔS(t)) as dense arrays (for inspection and analysis); t may be an array shaped to
        broadcast against (L, L), e.g. (k, 1, 1) for k instants at once."""
        wave_D = np.where(self.D_sin == 1, np.sin(self.D_freq * t), np.cos(self.D_freq * t))
        wave_S = np.where(self.S_sin == 1, np.sin(self.S_freq * t), np.cos(self.S_freq * t))
        return 0.1 * self.D_amp * wave_D, 0.1 * self.S_amp * wave_S

    def table(self) -> PerturbationTable:
        """The :class:`PerturbationTable` the compiled kernels read."""
        amp, idx = 0.1 * self.D_amp, self.D_freq + 6 * (1 - self.D_sin)
        return PerturbationTable(True, amp, idx, 0.1 * self.S_amp, self.S_freq + 6 * (1 - self.S_sin),
                                 np.ascontiguousarray(amp.T), np.ascontiguousarray(idx.T))  # fmt: skip


class PerturbationTable(NamedTuple):
    """The perturbation (64) as the kernels read it.

    ``perturbed`` (False: the plain network (61), arrays unread); D_amp (L, L) and S_amp (L,)
    the amplitudes 0.1·v_a; D_idx and S_idx the index of each entry's wave in the table of
    :func:`fill_waves` (v_b for sin(v_b t), 6 + v_b for cos(v_b t)); D_ampT, D_idxT: D_amp and
    D_idx transposed (C-contiguous), which :func:`perturbation_matrices_into` reads row by row.
    """

    perturbed: bool
    D_amp: np.ndarray
    D_idx: np.ndarray
    S_amp: np.ndarray
    S_idx: np.ndarray
    D_ampT: np.ndarray
    D_idxT: np.ndarray


def perturbation_table(pert: Perturbation | None) -> PerturbationTable:
    """``pert``'s table, or the placeholder for the unperturbed network (61) that kernels never read."""
    if pert is None:
        return PerturbationTable(False, np.zeros((1, 1)), np.ones((1, 1), np.int64), np.zeros(1), np.ones(1, np.int64),
                                 np.zeros((1, 1)), np.ones((1, 1), np.int64))  # fmt: skip
    return pert.table()


@njit(cache=True)
def fill_waves(t, waves):
    """waves[k] = sin(k t), waves[6 + k] = cos(k t) for k = 1..5 (t in [s])."""
    for k in range(1, 6):
        waves[k] = np.sin(k * t)
        waves[6 + k] = np.cos(k * t)


@njit(cache=True)
def perturbation_field(t, gamma, work, table, waves, ineq=None):
    """Add γ ΔD(t) e + ΔS(t) of (62) to the field in ``work`` (:class:`ndso.network.field.FieldWork`).

    ``work.e_x``, ``work.e_eta`` hold the projection error e; the sum goes into ``work.dx``,
    ``work.deta``. With ``ineq`` (:class:`ndso.network.field.InequalityTerms`) the state is
    [x; η; μ] (L = N + M + P): ``ineq.e_mu`` joins e and the last P rows go into ``ineq.dmu``.
    """
    e_x, e_eta = work.e_x, work.e_eta
    n = e_x.shape[0]
    m = e_eta.shape[0]
    p = 0
    if ineq is not None:
        p = ineq.e_mu.shape[0]
    fill_waves(t, waves)
    D_amp, D_idx = table.D_amp, table.D_idx
    for a in range(n + m + p):
        s = 0.0
        for b in range(n):
            s += D_amp[a, b] * waves[D_idx[a, b]] * e_x[b]
        for b in range(m):
            s += D_amp[a, n + b] * waves[D_idx[a, n + b]] * e_eta[b]
        if ineq is not None:
            for b in range(p):
                s += D_amp[a, n + m + b] * waves[D_idx[a, n + m + b]] * ineq.e_mu[b]
        add = gamma * s + table.S_amp[a] * waves[table.S_idx[a]]
        if a < n:
            work.dx[a] += add
        elif a < n + m:
            work.deta[a - n] += add
        elif ineq is not None:
            ineq.dmu[a - n - m] += add


@njit(cache=True, _nrt=False)  # as ndso.network.coupled.held_kinematics
def perturbation_matrices_into(t, table, waves, dDt, dS):
    """ΔD(t) into dDt (L, L) transposed (dDt[s, r] = ΔD[r, s], as the implicit step reads it), ΔS(t) into dS (L,)."""
    fill_waves(t, waves)
    L = dS.shape[0]
    ampT, idxT = table.D_ampT, table.D_idxT
    for s in range(L):  # row by row of the transposed tables: contiguous loads and stores
        for r in range(L):
            dDt[s, r] = ampT[s, r] * waves[idxT[s, r]]
    for r in range(L):
        dS[r] = table.S_amp[r] * waves[table.S_idx[r]]
