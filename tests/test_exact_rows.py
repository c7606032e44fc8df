"""The exact solver on degenerate rows: repeated rows, stalled proximal steps, infeasible instants reported."""

import os
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import Bounds, LinearConstraint, minimize

from ndso.config import load_experiment
from ndso.scheme import QP
from ndso.solvers import ExactQPSolver, SolveStatus, is_infeasible, least_violation
from ndso.solvers import exact as exact_module
from ndso.solvers.exact import distinct_rows, inequality_excess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CROSSING_AVOID = os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml")


def unreachable_qp(seed: int, p: int = 2, repeat: bool = True) -> tuple[QP, QP]:
    """(a QP whose task lies outside box ∩ rows, with every row given twice; the same QP with each row once)."""
    rng = np.random.default_rng(seed)
    n, m = 7, 3
    W = np.diag(rng.uniform(0.5, 2.0, n))
    C, d = rng.normal(size=(m, n)), rng.normal(size=n)
    A, b = rng.normal(size=(p, n)), rng.uniform(-0.2, 0.5, p)
    h = 4.0 * C @ rng.uniform(-3.0, 3.0, n)  # far outside what the unit box reaches
    once = QP(W, d, C, h, -np.ones(n), np.ones(n), A=A, b=b, labels=tuple(f"row {k}" for k in range(p)))
    if not repeat:
        return once, once
    twice = replace(once, A=np.repeat(A, 2, axis=0), b=np.repeat(b, 2),
                    labels=tuple(f"row {k}{c}" for k in range(p) for c in "ab"))  # fmt: skip
    return twice, once


def test_distinct_rows_merges_repeats_and_keeps_the_tightest():
    A = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1e-9]])
    b = np.array([1.0, 1.0, 3.0, 5.0, -1.0, 1.0])  # row 1 is row 0 halved (x ≤ 0.5, tighter); row 3 always met
    qp = QP(np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), -np.ones(2), np.ones(2), A=A, b=b)
    red, kept = distinct_rows(qp)
    assert list(kept) == [1, 2, 4, 5]  # row 5 differs by 1e-9 in direction: a different constraint
    np.testing.assert_array_equal(red.A, A[kept])
    assert red.labels == tuple(qp.labels[k] for k in kept)
    same, all_rows = distinct_rows(replace(qp, A=A[[0, 2]], b=b[[0, 2]], labels=()))
    assert all_rows.tolist() == [0, 1] and same.n_ineq == 2


@pytest.mark.parametrize("seed", range(12))
def test_repeated_rows_change_nothing_on_infeasible_qps(seed):
    """Repeated rows made DAQP cycle (exit −2) in the least-violation problem: now the answer is the same as without."""
    twice, once = unreachable_qp(seed)
    a, b = ExactQPSolver().solve(twice), ExactQPSolver().solve(once)
    assert a.status is SolveStatus.INFEASIBLE and b.status is SolveStatus.INFEASIBLE and a.infeasible
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-10)
    assert a.kkt < 1e-8 and np.all(a.mu >= -1e-12)
    np.testing.assert_allclose(a.mu[0::2] + a.mu[1::2], b.mu, rtol=0, atol=1e-8)  # each pair carries the single row's
    assert a.violations and a.violations[0].constraint.startswith("task row")
    assert is_infeasible(twice)
    np.testing.assert_array_equal(inequality_excess(twice), np.repeat(inequality_excess(once), 2))


def test_the_repeated_row_family_has_active_rows():
    """The family above really presses the task against its rows (else the comparison proves little)."""
    active = [np.any(ExactQPSolver().solve(unreachable_qp(s)[1]).mu > 1e-9) for s in range(12)]
    assert sum(active) >= 4


def _least_squares_oracle(qp: QP) -> float:
    """min ‖Cx − h‖ over the box and Ax ≤ b by SciPy's trust-constr (a different method, to ~1e-6)."""
    res = minimize(lambda x: 0.5 * np.sum((qp.C @ x - qp.h) ** 2), np.zeros(qp.n_vars),
                   jac=lambda x: qp.C.T @ (qp.C @ x - qp.h), method="trust-constr",
                   constraints=[LinearConstraint(qp.A, -np.inf, qp.b)], bounds=Bounds(qp.lower, qp.upper),
                   options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000})  # fmt: skip
    return float(np.linalg.norm(qp.C @ res.x - qp.h))


# seed 86: with DAQP's proximal step 1e-6 the outer iterations stall at the iteration limit (exit −4)
@pytest.mark.parametrize("seed", [86, 3, 11])
def test_least_violation_when_a_proximal_step_stalls(seed):
    qp, _ = unreachable_qp(seed, repeat=False)
    x = least_violation(qp)
    assert np.all(x >= qp.lower) and np.all(x <= qp.upper)
    assert np.max(qp.inequality_violation(x)) <= 1e-12
    assert qp.task_residual(x) <= _least_squares_oracle(qp) + 1e-6
    sol = ExactQPSolver().solve(qp)
    assert sol.status is SolveStatus.INFEASIBLE and sol.kkt < 1e-8
    np.testing.assert_allclose(qp.C @ sol.x, qp.C @ x, rtol=0, atol=1e-9)  # the reachable Cx is unique


def test_an_instant_the_backend_cannot_answer_is_reported_not_raised(monkeypatch):
    """If no proximal step reaches the least violation, the answer keeps the box and rows, flagged, named."""
    qp, _ = unreachable_qp(0)
    monkeypatch.setattr(exact_module, "_prox_solve", lambda *args: None)
    sol = ExactQPSolver().solve(qp)
    assert sol.status is SolveStatus.LEAST_VIOLATION and sol.infeasible
    assert "could not minimise the task residual" in sol.detail and "could not meet" in sol.detail
    assert np.all(sol.x >= qp.lower) and np.all(sol.x <= qp.upper)
    assert np.max(qp.inequality_violation(sol.x)) <= 1e-9  # the rows could be met, and are
    assert sol.violations and all(v.constraint.startswith("task row") for v in sol.violations)
    assert np.all(np.isnan(sol.mu)) and np.all(np.isnan(sol.eta))
    feasible = replace(qp, h=np.zeros(qp.n_eq), b=np.abs(qp.b))  # x = 0 meets it, but the backend cannot tell
    assert is_infeasible(feasible)  # undecided counts as infeasible, never as a success


def test_crossing_arms_with_stiff_gains_report_the_infeasible_instants():
    """The reported failure: ρ_p = 625, ρ_v = 50 on the avoidance example raised SolverError at t = 3.109 s.

    There two pairs (L.link5 / R.link5 and L.link5 / R.link7: R's links 5 and 7 meet at a joint, the
    witness point on R sits there) gave the same row twice. The run now goes on past that instant, keeps
    the margin, and reports the task given up.
    """
    exp = load_experiment(CROSSING_AVOID)
    exp.settings = replace(exp.settings, rho_p=625.0, rho_v=50.0)
    exp.options = replace(exp.options, duration=3.12)
    res = exp.run()
    m = res.metrics
    margin = exp.collision.settings.margin
    assert m.collision.min_distance_m >= margin - 1e-6 and m.collision.below_floor == 0
    assert m.infeasible_steps > 0 and m.collision.rows_given_up == 0  # the task, not the rows, was given up
    assert res.series["infeasible"][-20:].all()  # around 3.109 s too


def test_a_backend_that_fails_everywhere_gives_a_reported_answer_not_an_exception(monkeypatch):
    """Whichever solve the backend fails on (the first, the least-violation or the refinement), solve() reports."""
    _, qp = unreachable_qp(3)
    calls = []

    def failing(problem, backend, settings=None):
        calls.append(backend)
        raise exact_module.SolverError(f"{backend} failed: a test")

    monkeypatch.setattr(exact_module, "_daqp", failing)
    sol = ExactQPSolver().solve(qp)
    assert calls  # the backend was asked
    assert sol.status is SolveStatus.LEAST_VIOLATION and sol.infeasible
    assert "a test" in sol.detail
    assert np.all(sol.x >= qp.lower) and np.all(sol.x <= qp.upper)  # the limits kept


def test_a_failed_refinement_keeps_the_least_violation_point(monkeypatch):
    _, qp = unreachable_qp(3)
    want = ExactQPSolver().solve(qp)

    def failing(self, relaxed):
        raise exact_module.SolverError("daqp failed: a test")

    monkeypatch.setattr(ExactQPSolver, "_refine", failing)
    sol = ExactQPSolver().solve(qp)
    assert sol.status is SolveStatus.LEAST_VIOLATION and sol.infeasible
    assert np.linalg.norm(qp.C @ sol.x - qp.h) == pytest.approx(np.linalg.norm(qp.C @ want.x - qp.h), rel=1e-6)
