"""The compiled solver for QPs with inequality rows: KKT points, the exact solver's x, infeasibility reported."""

from dataclasses import replace

import numpy as np
import pytest

from ndso.scheme import QP
from ndso.solvers import ExactQPSolver, SolveStatus
from ndso.solvers.dual_newton_rows import DualNewtonRowsSolver, _eval, dual_newton_rows_solve, rows_work


def _random_qp(rng, p, n=14, arms=2):
    """A feasible QP like the controller's: W diagonal, one 3-row block of C per arm, p rows coupling the arms.

    A point x_f inside the box meets Cx = h and Ax ≤ b; the rows' slack is zero for about a fifth of
    them and the linear term is large, so that the optimum presses on several rows and bounds.
    """
    nk = n // arms
    C = np.zeros((3 * arms, n))
    for k in range(arms):
        C[3 * k : 3 * k + 3, nk * k : nk * (k + 1)] = rng.normal(size=(3, nk))
    w = rng.uniform(0.5, 2.0, n)
    lo, hi = -rng.uniform(1.0, 5.0, n), rng.uniform(1.0, 5.0, n)
    xf = rng.uniform(0.5 * lo, 0.5 * hi)
    A = rng.normal(size=(p, n))
    slack = rng.uniform(0.0, 0.5, p) * (rng.random(p) < 0.8)
    b = A @ xf + slack
    return QP(np.diag(w), rng.normal(size=n) * 5.0, C, C @ xf, lo, hi, blocks=(0, nk, n), A=A, b=b)


def test_random_qps_with_rows_match_the_exact_solver():
    rng = np.random.default_rng(7)
    exact = ExactQPSolver()
    active = []
    for _ in range(200):
        qp = _random_qp(rng, int(rng.integers(1, 13)))
        ref = exact.solve(qp)
        assert ref.status == SolveStatus.SOLVED
        sol = DualNewtonRowsSolver().solve(qp)  # cold: no warm start
        assert not sol.fell_back and sol.status == SolveStatus.SOLVED
        assert sol.kkt_residual(qp) < 1e-8
        assert np.all(sol.mu >= 0.0)
        assert np.max(np.abs(sol.x - ref.x)) < 1e-8
        active.append(int(np.sum(ref.mu > 1e-9)))
    assert max(active) >= 5 and sum(a > 0 for a in active) > 150  # the rows did bind


def test_the_warm_start_from_the_last_answer_needs_at_most_one_step():
    rng = np.random.default_rng(3)
    qp = _random_qp(rng, 10)
    solver = DualNewtonRowsSolver()
    first = solver.solve(qp)
    again = solver.solve(replace(qp, d=qp.d + 1e-9))
    assert first.iterations > 1 and again.iterations <= 1
    assert np.max(np.abs(again.x - ExactQPSolver().solve(replace(qp, d=qp.d + 1e-9)).x)) < 1e-8


@pytest.mark.parametrize("seed", range(10))
def test_infeasible_rows_are_reported_not_answered(seed):
    rng = np.random.default_rng(seed)
    qp = _random_qp(rng, 4)
    # a row and its opposite that cannot both hold: a·x ≤ b₀ and −a·x ≤ −b₀ − 0.5
    bad = replace(qp, A=np.vstack([qp.A, -qp.A[0]]), b=np.concatenate([qp.b, [-qp.b[0] - 0.5]]), labels=())
    x, y = np.empty(14), np.zeros(6 + 5)
    it = dual_newton_rows_solve(np.diag(bad.W).copy(), bad.d, bad.C, bad.h, bad.A, bad.b, bad.lower, bad.upper, x, y,
                                1e-12, 100, rows_work(11, 14))  # fmt: skip
    assert it == -1
    sol = DualNewtonRowsSolver().solve(bad)
    assert sol.fell_back and sol.status == SolveStatus.INFEASIBLE and sol.violations


def test_an_infeasible_task_with_rows_is_reported():
    rng = np.random.default_rng(11)
    qp = _random_qp(rng, 3)
    far = replace(qp, h=qp.h + 30.0)  # no x in the box reaches this task
    sol = DualNewtonRowsSolver().solve(far)
    assert sol.fell_back and sol.status == SolveStatus.INFEASIBLE


def test_one_pass_gives_the_duals_gradient_and_value():
    """_eval: x(y) = clip(W⁻¹(Cᵀη − Aᵀμ − d)), ∇q = (h − Cx, Ax − b) and q(y) = the Lagrangian at x(y)."""
    rng = np.random.default_rng(13)
    for _ in range(50):
        p = int(rng.integers(1, 11))
        qp = _random_qp(rng, p)
        w, m = np.diag(qp.W).copy(), qp.n_eq
        y = np.concatenate([rng.normal(size=m) * 10.0, np.abs(rng.normal(size=p))])
        x, v, g = np.empty(14), np.empty(14), np.empty(m + p)
        value = _eval(w, qp.d, qp.C, qp.h, qp.A, qp.b, qp.lower, qp.upper, y, x, v, g)
        u = (qp.C.T @ y[:m] - qp.A.T @ y[m:] - qp.d) / w
        assert np.allclose(v, u, rtol=1e-13, atol=1e-13)
        assert np.array_equal(x, np.clip(v, qp.lower, qp.upper))
        grad = np.concatenate([qp.h - qp.C @ x, qp.A @ x - qp.b])
        assert np.allclose(g, grad, rtol=1e-12, atol=1e-12)
        lag = 0.5 * x @ (w * x) + qp.d @ x - y[:m] @ (qp.C @ x - qp.h) + y[m:] @ (qp.A @ x - qp.b)
        assert abs(value - lag) <= 1e-11 * (1.0 + abs(lag))
