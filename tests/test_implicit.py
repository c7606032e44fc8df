"""The implicit network step: its linear algebra, its step equation and its fixed point."""

import numpy as np
import pytest

from ndso.network.implicit import LVIData, StepScratch, implicit_network_step, lu_solve_transposed, lvi_data
from ndso.scheme import SchemeSettings, build_qp
from ndso.scheme.terms import QPTerms, structure
from ndso.solvers import get_solver
from ndso.tasks import paper_pentagram

TASK = paper_pentagram()
GAMMA = 1e5
VARPI = 1e10


def _lvi(qp):
    n, m = qp.d.shape[0], qp.h.shape[0]
    M, qv, ulo, uhi = np.empty((n + m, n + m)), np.empty(n + m), np.empty(n + m), np.empty(n + m)
    rows = structure(qp.W, qp.C, TASK.system.starts)
    lvi_data(qp.W, qp.C, QPTerms(qp.d, qp.h, qp.lower, qp.upper), VARPI, rows, LVIData(M, qv, ulo, uhi))
    return M, qv, ulo, uhi


def _tight_qp(seed):
    """The scheme's QP at a random state, box ±30 rad/s² but four entries narrowed so they bind."""
    rng = np.random.default_rng(seed)
    qp = build_qp(TASK, SchemeSettings(), 0.0, TASK.q0 + rng.uniform(-0.01, 0.01, 14), rng.uniform(-0.1, 0.1, 14))
    lo, hi = np.full(14, -30.0), np.full(14, 30.0)
    qp = type(qp)(qp.W, qp.d, qp.C, qp.h, lo, hi, 0, qp.blocks)
    x = get_solver("exact").solve(qp).x
    lo, hi = lo.copy(), hi.copy()
    inside = np.flatnonzero((x > lo + 0.5) & (x < hi - 0.5))
    assert inside.size >= 4
    pick = rng.choice(inside, 4, replace=False)
    hi[pick[:2]] = x[pick[:2]] - 0.3
    lo[pick[2:]] = x[pick[2:]] + 0.3
    return type(qp)(qp.W, qp.d, qp.C, qp.h, lo, hi, 0, qp.blocks)


def _step(u, u_hist, M, dD, qv, ulo, uhi, dS, h, idx, act=None):
    L = idx.shape[0]
    act = np.zeros(L, np.int64) if act is None else act
    scratch = StepScratch(np.empty((L, L)), np.empty((L, L)), np.empty((L, L)), np.empty(L), np.empty(L), np.empty(L),
                          np.empty(L, np.int64), np.empty(L, np.int64))  # fmt: skip
    lvi = LVIData(M, qv, ulo, uhi)
    return implicit_network_step(u, u_hist, lvi, np.ascontiguousarray(dD.T), dS, h, GAMMA, idx, L, act, scratch, 8), act


def test_lu_solve_matches_numpy():
    rng = np.random.default_rng(0)
    for L in (1, 3, 10, 20):
        K = rng.normal(size=(L, L)) + 0.1 * np.eye(L)
        b = rng.normal(size=L)
        Kt, bc = np.ascontiguousarray(K.T), b.copy()  # the solver takes K transposed
        assert lu_solve_transposed(Kt, bc, L, np.empty(L, np.int64))
        np.testing.assert_allclose(bc, np.linalg.solve(K, b), rtol=1e-10, atol=1e-12)
    assert not lu_solve_transposed(np.zeros((2, 2)), np.ones(2), 2, np.empty(2, np.int64))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_step_solves_the_piecewise_linear_step_equation(seed):
    """u⁺ = u + h(γ G e(u⁺) + ΔS) holds with e from the dense formula, after the active set changed."""
    rng = np.random.default_rng(seed)
    qp = _tight_qp(seed)
    M, qv, ulo, uhi = _lvi(qp)
    N = M.shape[0]
    dD = 0.1 * rng.uniform(-0.5, 0.5, (N, N))  # a perturbation ΔD: the gain is dense
    G = np.eye(N) + M.T + dD
    dS = 0.1 * rng.uniform(-0.5, 0.5, N)
    u = rng.normal(size=N)
    u0 = u.copy()
    h = 2e-4
    (err, solves), act = _step(u, u0, M, dD, qv, ulo, uhi, dS, h, np.arange(N, dtype=np.int64))
    e = np.clip(u - (M @ u + qv), ulo, uhi) - u
    np.testing.assert_allclose(u, u0 + h * (GAMMA * G @ e + dS), rtol=0, atol=1e-9 * np.abs(u).max())
    assert err == pytest.approx(np.abs(e).max(), rel=1e-9)
    assert 1 < solves <= 8 and np.any(act != 0)  # started all-free, ended with bounds active


def test_fixed_point_of_the_step_is_the_qp_solution():
    """Steps from u = 0 with constant data settle at the network's equilibrium, the QP's solution.

    The steps are long (1 s): with bounds active the network has modes as slow as ~20 s⁻¹, and
    backward Euler contracts each mode λ by 1/(1 + hλ) per step at any h.
    """
    qp = _tight_qp(4)
    M, qv, ulo, uhi = _lvi(qp)
    N = M.shape[0]
    no_dD = np.zeros((N, N))
    u = np.zeros(N)
    act = None
    for _ in range(100):
        (err, _), act = _step(u, u.copy(), M, no_dD, qv, ulo, uhi, np.zeros(N), 1.0, np.arange(N, dtype=np.int64), act)
    assert err < 1e-10
    x = get_solver("exact").solve(qp).x
    np.testing.assert_allclose(u[:14], x, atol=1e-8)
    assert qp.kkt_residual(u[:14], u[14:]) < 1e-9  # η is the multiplier of Cx = h


def test_arm_blocks_give_the_same_step_as_the_whole():
    """Without ΔD the arms do not interact: solving per arm equals solving the 20 × 20 system."""
    rng = np.random.default_rng(9)
    qp = _tight_qp(9)
    M, qv, ulo, uhi = _lvi(qp)
    N = M.shape[0]
    no_dD = np.zeros((N, N))
    u0 = rng.normal(size=N)
    whole = u0.copy()
    _step(whole, u0, M, no_dD, qv, ulo, uhi, np.zeros(N), 2e-4, np.arange(N, dtype=np.int64))
    parts = u0.copy()
    for idx in (np.r_[0:7, 14:17], np.r_[7:14, 17:20]):
        _step(parts, u0, M, no_dD, qv, ulo, uhi, np.zeros(N), 2e-4, idx.astype(np.int64))
    np.testing.assert_allclose(parts, whole, rtol=1e-10, atol=1e-10)
