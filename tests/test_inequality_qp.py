"""QPs with general inequalities Ax ≤ b: exact solver, LVI-PDNN network, infeasibility reports."""

import numpy as np
import pytest

from ndso.exceptions import ShapeError
from ndso.network.field import NetworkParams, field_work, inequality_terms, network_field
from ndso.network.perturbation import Perturbation, perturbation_field
from ndso.scheme import QP, VARPI
from ndso.scheme.terms import QPTerms, structure
from ndso.solvers import ExactQPSolver, LVIPDNNSolver, PerturbedLVIPDNNSolver, SolveStatus, is_infeasible

SEEDS = range(8)


def random_qp(seed: int, n: int = 7, m: int = 3, p: int = 6, diagonal: bool = True) -> QP:
    """A feasible QP: x0 strictly inside the box meets Cx = h and Ax ≤ b, several rows tight at the optimum."""
    rng = np.random.default_rng(seed)
    if diagonal:
        W = np.diag(rng.uniform(0.5, 2.0, n))
    else:
        L = rng.normal(size=(n, n))
        W = L @ L.T / n + np.eye(n)
    C = rng.normal(size=(m, n))
    x0 = rng.uniform(-0.5, 0.5, n)
    A = rng.normal(size=(p, n))
    b = A @ x0 + rng.uniform(0.0, 0.3, p)
    d = 3.0 * rng.normal(size=n)  # pulls the optimum against the rows
    return QP(W, d, C, C @ x0, -np.ones(n), np.ones(n), A=A, b=b)


def active_rows(qp: QP, x: np.ndarray) -> int:
    return int(np.sum(np.abs(qp.A @ x - qp.b) < 1e-9))


@pytest.mark.parametrize("seed", SEEDS)
def test_exact_solver_meets_kkt_with_inequalities(seed):
    qp = random_qp(seed, diagonal=seed % 2 == 0)
    sol = ExactQPSolver().solve(qp)
    assert sol.status is SolveStatus.SOLVED and not sol.infeasible
    assert sol.kkt_residual(qp) < 1e-8
    assert sol.primal_residual(qp) < 1e-8
    assert np.all(sol.mu >= -1e-12) and sol.mu.shape == (qp.n_ineq,)
    # complementarity and stationarity, written out
    assert np.max(np.abs(sol.mu * (qp.b - qp.A @ sol.x))) < 1e-8


def test_some_random_qps_have_active_inequalities():
    """The random family really exercises the rows (otherwise the tests above prove little)."""
    actives = [active_rows(qp, ExactQPSolver().solve(qp).x) for qp in map(random_qp, SEEDS)]
    assert sum(a > 0 for a in actives) >= len(actives) // 2


@pytest.mark.parametrize("seed", SEEDS)
def test_network_equals_exact_with_inequalities(seed):
    qp = random_qp(seed, diagonal=seed % 2 == 0)
    exact = ExactQPSolver().solve(qp)
    net = LVIPDNNSolver().solve(qp)
    assert net.status is SolveStatus.SOLVED
    assert np.max(np.abs(net.x - exact.x)) < 1e-6
    assert np.max(np.abs(net.mu - exact.mu)) < 1e-6
    assert net.kkt_residual(qp) < 1e-8


def _dense_field(qp: QP, u: np.ndarray, gamma: float, varpi: float = VARPI) -> tuple[np.ndarray, np.ndarray]:
    """(e, u̇) of the LVI-PDNN for u = [x; η; μ] from the dense M, q of ``QP.lvi``; Ω's bound ϖ on η and μ."""
    M, q, lo, hi = qp.lvi()
    n, m, p = qp.n_vars, qp.n_eq, qp.n_ineq
    lower = np.concatenate([lo, np.full(m, -varpi), np.zeros(p)])
    upper = np.concatenate([hi, np.full(m, varpi), np.full(p, varpi)])
    e = np.clip(u - (M @ u + q), lower, upper) - u
    return e, gamma * (np.eye(n + m + p) + M.T) @ e


def _compiled_field(qp: QP, u: np.ndarray, gamma: float, varpi: float = VARPI):
    n, m = qp.n_vars, qp.n_eq
    x, eta, mu = u[:n].copy(), u[n : n + m].copy(), u[n + m :].copy()
    work = field_work(n, m)
    ineq = inequality_terms(qp.A, qp.b, mu)
    net = NetworkParams(qp.W, gamma, varpi, varpi)
    terms = QPTerms(qp.d, qp.h, qp.lower, qp.upper)
    err = network_field(x, eta, qp.C, net, structure(qp.W, qp.C), terms, work, ineq)
    return err, work, ineq


@pytest.mark.parametrize("seed, varpi", [(0, VARPI), (1, VARPI), (2, 0.4)])
def test_compiled_field_is_the_lvi_field_with_inequalities(seed, varpi):
    """network_field with rows = γ(I + Mᵀ)(P_Ω(u − (Mu + q)) − u), M and Ω of docs/equations.md (a small ϖ: η
    and μ clamped by the scheme's ϖ alike)."""
    qp = random_qp(seed, diagonal=seed == 0)
    rng = np.random.default_rng(seed + 10)
    u = rng.normal(size=qp.n_vars + qp.n_eq + qp.n_ineq)
    u[-qp.n_ineq :] = np.abs(u[-qp.n_ineq :]) * (rng.uniform(size=qp.n_ineq) > 0.3)
    if varpi < 1.0:
        assert np.any(u[-qp.n_ineq :] + qp.A @ u[: qp.n_vars] - qp.b > varpi)  # μ + Ax − b above ϖ: the bound binds
    e, du = _dense_field(qp, u, 7.0, varpi)
    err, work, ineq = _compiled_field(qp, u, 7.0, varpi)
    got = np.concatenate([work.dx, work.deta, ineq.dmu])
    assert np.allclose(got, du, rtol=0, atol=1e-12)
    assert err == pytest.approx(np.max(np.abs(e)), abs=1e-14)


def test_perturbed_field_covers_the_multipliers():
    """(62) with rows: γ(I + Mᵀ + ΔD)e + ΔS over the whole state [x; η; μ] (L = N + M + P)."""
    qp = random_qp(3)
    L = qp.n_vars + qp.n_eq + qp.n_ineq
    u = np.random.default_rng(5).normal(size=L)
    gamma, t = 3.0, 0.37
    pert = Perturbation(L, seed=4)
    e, du = _dense_field(qp, u, gamma)
    dD, dS = pert.matrices(t)
    _, work, ineq = _compiled_field(qp, u, gamma)
    perturbation_field(t, gamma, work, pert.table(), np.empty(12), ineq)
    got = np.concatenate([work.dx, work.deta, ineq.dmu])
    assert np.allclose(got, du + gamma * dD @ e + dS, rtol=0, atol=1e-12)


def test_perturbed_network_solves_qps_with_inequalities():
    qp = random_qp(2)
    sol = PerturbedLVIPDNNSolver(seed=1).solve(qp)
    assert sol.mu.shape == (qp.n_ineq,) and np.all(np.isfinite(sol.x))
    assert np.all(sol.x >= qp.lower) and np.all(sol.x <= qp.upper)


def test_infeasible_rows_are_named_with_the_least_violation():
    """Row 0 asks aᵀx ≤ −100 in the box |x| ≤ 1: it misses by exactly 100 − ‖a‖₁, the others are met."""
    rng = np.random.default_rng(0)
    n = 5
    a = rng.normal(size=n)
    A = np.vstack([a, np.eye(n)[0]])
    b = np.array([-100.0, 2.0])  # row 1 (x₀ ≤ 2) never binds in the box
    qp = QP(np.eye(n), np.zeros(n), np.zeros((0, n)), np.zeros(0), -np.ones(n), np.ones(n), A=A, b=b,
            labels=("wall", "x0 cap"))  # fmt: skip
    assert is_infeasible(qp)
    sol = ExactQPSolver().solve(qp)
    assert sol.infeasible and sol.status is SolveStatus.INFEASIBLE
    assert [v.constraint for v in sol.violations] == ["wall"]
    assert sol.violations[0].amount == pytest.approx(100.0 - np.abs(a).sum(), abs=1e-7)
    assert "wall" in sol.detail
    assert np.allclose(sol.x, -np.sign(a), atol=1e-7)  # the box corner nearest the wall
    assert np.all(sol.x >= qp.lower) and np.all(sol.x <= qp.upper)


def test_task_gives_way_to_the_inequalities():
    """Feasible rows, unreachable task: the rows hold, the task rows that miss are named."""
    n = 4
    C = np.eye(n)[:1]  # x₀ = 0.9 wanted
    qp = QP(np.eye(n), np.zeros(n), C, np.array([0.9]), -np.ones(n), np.ones(n), A=np.eye(n)[:1], b=np.array([0.5]))
    sol = ExactQPSolver().solve(qp)
    assert sol.infeasible
    assert sol.x[0] == pytest.approx(0.5, abs=1e-9)
    assert [v.constraint for v in sol.violations] == ["task row 0"]
    assert sol.violations[0].amount == pytest.approx(0.4, abs=1e-9)
    net = LVIPDNNSolver(max_steps=5000).solve(qp)
    assert net.infeasible and net.status is SolveStatus.NOT_CONVERGED and "task row 0" in net.detail


def test_qp_without_rows_is_unchanged():
    qp = random_qp(0)
    plain = QP(qp.W, qp.d, qp.C, qp.h, qp.lower, qp.upper)
    assert plain.n_ineq == 0 and plain.A.shape == (0, plain.n_vars)
    M, q, _, _ = plain.lvi()
    assert M.shape == (plain.n_vars + plain.n_eq,) * 2 and q.shape == (plain.n_vars + plain.n_eq,)
    sol = ExactQPSolver().solve(plain)
    assert sol.mu.shape == (0,) and sol.kkt_residual(plain) < 1e-8


def test_inequality_shapes_are_checked():
    qp = random_qp(0)
    with pytest.raises(ShapeError, match=r"shape \(P, 7\)"):
        QP(qp.W, qp.d, qp.C, qp.h, qp.lower, qp.upper, A=np.ones((2, 3)), b=np.ones(2))
    with pytest.raises(ShapeError, match=r"b must have shape \(2,\)"):
        QP(qp.W, qp.d, qp.C, qp.h, qp.lower, qp.upper, A=np.ones((2, 7)), b=np.ones(3))
    with pytest.raises(ShapeError, match="1 inequality labels for 2 rows"):
        QP(qp.W, qp.d, qp.C, qp.h, qp.lower, qp.upper, A=np.ones((2, 7)), b=np.ones(2), labels=("a",))


@pytest.mark.parametrize("seed", SEEDS)
def test_unreachable_task_never_relaxes_rows_that_can_be_met(seed):
    """Task far out of reach, rows feasible: the answer meets every row (none reported), gives up only task rows."""
    qp = random_qp(seed)
    far = QP(qp.W, qp.d, qp.C, 50.0 * qp.h + 10.0, qp.lower, qp.upper, A=qp.A, b=qp.b)
    sol = ExactQPSolver().solve(far)
    assert sol.infeasible
    assert sol.violations and all(v.constraint.startswith("task row") for v in sol.violations)
    assert np.max(far.A @ sol.x - far.b) <= 1e-9
    assert np.all(sol.x >= far.lower) and np.all(sol.x <= far.upper)


def test_rows_are_met_below_the_backends_default_tolerance():
    """x₀ ≥ 1e-7 (a collision row just inside its margin): met exactly, not within DAQP's default 1e-6."""
    n = 3
    qp = QP(np.eye(n), np.zeros(n), np.zeros((0, n)), np.zeros(0), -np.ones(n), np.ones(n), A=-np.eye(n)[:1],
            b=np.array([-1e-7]))  # fmt: skip
    sol = ExactQPSolver().solve(qp)
    assert sol.status is SolveStatus.SOLVED and not sol.violations
    assert sol.x[0] == pytest.approx(1e-7, rel=1e-9)
    assert sol.kkt_residual(qp) < 1e-12


def test_which_solvers_honour_rows():
    from ndso.solvers import get_solver

    assert ExactQPSolver.supports_inequalities and LVIPDNNSolver.supports_inequalities
    assert PerturbedLVIPDNNSolver.supports_inequalities
    assert not get_solver("pinv").supports_inequalities  # must refuse QPs with rows until extended
