"""The implicit step's fast paths against a dense solve of the same step equation.

For an active set S the step is the linear system (I + hγ G A_S) u⁺ = u_hist + hγ G c_S + h ΔS
(docs/equations.md, "The implicit step on a block"); with ``max_sets = 1`` a kernel makes exactly
one solve on the set it is given, so its u⁺ can be checked against numpy.linalg.solve of that
system built here from its definition.
"""

import numpy as np
import pytest

from ndso.network.implicit import LVIData, implicit_network_step, step_scratch
from ndso.network.reduced import reduced_network_step, reduced_scratch

GAMMA = 1e5
H = 2e-4 * 2 / 3  # a BDF2 step's h'
VARPI = 1e10


def _block(rng, n, m, N_pad=3):
    """A random block embedded in a larger state: M = [[I, −Eᵀ], [E, 0]] on idx, other entries elsewhere."""
    N = n + m + N_pad
    perm = rng.permutation(N)
    idx = np.sort(perm[: n + m])  # joints first, then multipliers, as the integrator's blocks are
    xs, ys = idx[:n], idx[n:]
    E = rng.normal(size=(m, n))
    M = rng.normal(size=(N, N))  # entries outside the block: never read
    M[np.ix_(idx, idx)] = 0.0
    M[np.ix_(xs, xs)] = np.eye(n)
    M[np.ix_(ys, xs)] = E
    M[np.ix_(xs, ys)] = -E.T
    qv = rng.normal(size=N)
    lo, hi = np.full(N, -VARPI), np.full(N, VARPI)
    lo[xs], hi[xs] = -rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 2.0, n)
    return LVIData(M, qv, lo, hi), idx.astype(np.int64)


def _dense_solution(lvi, dD, dS, u_hist, idx, act, h):
    """u⁺ on the block from the step equation for the set ``act``, by numpy.linalg.solve."""
    M, qv, lo, hi = lvi
    Mb = M[np.ix_(idx, idx)]
    L = len(idx)
    A = np.where((act == 0)[:, None], Mb, np.eye(L))
    c = np.where(act == 0, -qv[idx], np.where(act < 0, lo[idx], hi[idx]))
    G = np.eye(L) + Mb.T + dD[np.ix_(idx, idx)]
    K = np.eye(L) + h * GAMMA * G @ A
    return np.linalg.solve(K, u_hist[idx] + h * GAMMA * G @ c + h * dS[idx])


def _random_act(rng, n, m, clamp_duals=False):
    act = np.zeros(n + m, np.int64)
    act[:n] = rng.choice([-1, 0, 0, 1], n)
    if clamp_duals:
        act[n + rng.integers(m)] = rng.choice([-1, 1])
    return act


@pytest.mark.parametrize("n,m", [(7, 3), (7, 6), (14, 12), (3, 3)])
def test_reduced_step_is_the_dense_solve(n, m):
    """Random blocks and random active sets (joints clamped low, free, high): one solve each, to 1e-12."""
    rng = np.random.default_rng(100 * n + m)
    for _ in range(20):
        lvi, idx = _block(rng, n, m)
        N = lvi.M.shape[0]
        u_hist, dS = rng.normal(size=N), 0.1 * rng.normal(size=N)
        act = _random_act(rng, n, m)
        want = _dense_solution(lvi, np.zeros((N, N)), dS, u_hist, idx, act, H)
        u = rng.normal(size=N)
        outside = np.setdiff1d(np.arange(N), idx)
        before = u[outside].copy()
        err, solves = reduced_network_step(u, u_hist, lvi, dS, H, GAMMA, idx, n, n + m, act.copy(),
                                           reduced_scratch(n, m), 1)  # fmt: skip
        assert solves >= 1  # not declined
        np.testing.assert_allclose(u[idx], want, rtol=0, atol=1e-12 * np.abs(want).max())
        np.testing.assert_array_equal(u[outside], before)  # only the block is written
        # and the dense step's own solve agrees
        u2 = rng.normal(size=N)
        implicit_network_step(u2, u_hist, lvi, np.zeros((N, N)), dS, H, GAMMA, idx, n + m, act.copy(),
                              step_scratch(n + m), 1)  # fmt: skip
        np.testing.assert_allclose(u2[idx], want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_reduced_step_settles_on_the_dense_steps_active_set():
    """With the active-set search, the reduced and dense steps end on the same set and the same u⁺."""
    rng = np.random.default_rng(7)
    changed = 0
    for _ in range(30):
        n, m = 7, 6
        lvi, idx = _block(rng, n, m)
        N = lvi.M.shape[0]
        u_hist = rng.normal(size=N)
        dS = np.zeros(N)
        guess = np.zeros(n + m, np.int64)
        u1, a1 = np.zeros(N), guess.copy()
        e1, s1 = reduced_network_step(u1, u_hist, lvi, dS, H, GAMMA, idx, n, n + m, a1, reduced_scratch(n, m), 8)
        u2, a2 = np.zeros(N), guess.copy()
        e2, s2 = implicit_network_step(u2, u_hist, lvi, np.zeros((N, N)), dS, H, GAMMA, idx, n + m, a2,
                                       step_scratch(n + m), 8)  # fmt: skip
        assert s1 == s2 and 1 <= s1 <= 9  # 9: the set did not settle in 8 solves, the last one kept by both
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_allclose(u1[idx], u2[idx], rtol=0, atol=1e-12 * np.abs(u2[idx]).max())
        assert e1 == pytest.approx(e2, rel=1e-9, abs=1e-12)
        changed += 1 < s1 <= 8
    assert changed >= 5  # the search changed the set and settled in many of the draws


def test_reduced_step_declines_a_clamped_multiplier():
    """A clamped task multiplier is left to the dense step: (inf, 0), whatever the rest."""
    rng = np.random.default_rng(3)
    lvi, idx = _block(rng, 7, 6)
    N = lvi.M.shape[0]
    act = _random_act(rng, 7, 6, clamp_duals=True)
    err, solves = reduced_network_step(np.zeros(N), rng.normal(size=N), lvi, np.zeros(N), H, GAMMA, idx, 7, 13, act,
                                       reduced_scratch(7, 6), 8)  # fmt: skip
    assert solves == 0 and err == np.inf


@pytest.mark.parametrize("pad", [0, 3], ids=["whole-state", "embedded-block"])
@pytest.mark.parametrize("clamp_duals", [False, True])
def test_dense_step_is_the_dense_solve_perturbed(clamp_duals, pad):
    """The dense step with a perturbation ΔD (dense gain), general W, random sets: numpy's solve to 1e-12.

    pad 0: the block is the whole state in order (M read in place, as in a perturbed run);
    pad 3: the block is scattered in a larger state.
    """
    rng = np.random.default_rng(11 + clamp_duals)
    for _ in range(20):
        n, m = 14, 6
        lvi, idx = _block(rng, n, m, pad)
        assert (np.all(np.diff(idx) == 1)) == (pad == 0)
        N = lvi.M.shape[0]
        xs = idx[:n]
        lvi.M[np.ix_(xs, xs)] = np.diag(rng.uniform(0.5, 2.0, n))  # a weighted W
        dD = 0.1 * rng.uniform(-0.5, 0.5, (N, N))
        u_hist, dS = rng.normal(size=N), 0.1 * rng.normal(size=N)
        act = _random_act(rng, n, m, clamp_duals)
        want = _dense_solution(lvi, dD, dS, u_hist, idx, act, H)
        u = rng.normal(size=N)
        dDt = np.ascontiguousarray(dD.T)  # the step reads ΔD transposed
        implicit_network_step(u, u_hist, lvi, dDt, dS, H, GAMMA, idx, n + m, act.copy(), step_scratch(n + m), 1)
        np.testing.assert_allclose(u[idx], want, rtol=0, atol=1e-12 * np.abs(want).max())
