"""The controller on infeasible QPs: the exact solver's least-violation answer, without leaving compiled code."""

import numpy as np
import pytest
import qpsolvers

from ndso.controller import Controller
from ndso.scheme import QP, SchemeSettings, build_qp
from ndso.simulation import SimulationOptions, simulate
from ndso.solvers import ExactQPSolver, SolveStatus, is_infeasible, least_violation
from ndso.solvers.lexicographic import solve_least_violation
from ndso.tasks import paper_pentagram


def random_qp(rng: np.random.Generator, trial: int, K: int = 2, nk: int = 7) -> QP:
    """A separable QP with the scheme's shape; some with a joint that does not move the tip, parallel
    columns or a point box, and h from inside the reachable set to far outside it."""
    n = K * nk
    C = np.zeros((3 * K, n))
    for k in range(K):
        C[3 * k : 3 * k + 3, k * nk : (k + 1) * nk] = 0.5 * rng.normal(size=(3, nk))
        if trial % 3 == 0:
            C[3 * k : 3 * k + 3, (k + 1) * nk - 1] = 0.0
        if trial % 5 == 0:
            C[3 * k : 3 * k + 3, k * nk + 1] = 2.0 * C[3 * k : 3 * k + 3, k * nk + 2]
    lo, hi = -rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 2.0, n)
    if trial % 4 == 0:
        lo[3] = hi[3] = 0.3
    h = C @ rng.uniform(lo, hi) + rng.normal(size=3 * K) * rng.choice([0.01, 0.3, 1.0, 5.0, 50.0])
    return QP(np.diag(rng.uniform(0.5, 2.0, n)), rng.normal(size=n), C, h, lo, hi, blocks=tuple(range(0, n + 1, nk)))


def well_posed_reference(qp: QP) -> np.ndarray:
    """The lexicographic answer by another route: joints the violation holds at a bound stay there, the rest
    by DAQP on the task rows orthogonal to the violation ν (a QP with interior points, unlike C x = r*)."""
    x_ls = least_violation(qp)
    x = x_ls.copy()
    b = qp.blocks
    assert b is not None
    for k in range(len(b) - 1):
        s, e, r = b[k], b[k + 1], slice(3 * k, 3 * k + 3)
        C, h, lo, hi = qp.C[r, s:e], qp.h[r], qp.lower[s:e], qp.upper[s:e]
        nu = h - C @ x_ls[s:e]
        if np.linalg.norm(nu) > 1e-9 * (1 + np.abs(h).max()):
            held = np.abs(C.T @ nu) > 1e-6 * np.linalg.norm(C, axis=0).max() * np.linalg.norm(nu)
            Q = np.linalg.svd(nu[:, None])[0][:, 1:]  # orthonormal basis of ν⊥
            A, rhs = Q.T @ C[:, ~held], Q.T @ (C[:, ~held] @ x_ls[s:e][~held])
        else:
            held = np.zeros(e - s, bool)
            A, rhs = C, h
        W = qp.W[s:e, s:e][np.ix_(~held, ~held)]
        x[s:e][~held] = qpsolvers.solve_qp(W, qp.d[s:e][~held], None, None, A, rhs, lo[~held], hi[~held], solver="daqp")
    return x


def test_least_violation_kernel_matches_the_exact_solver_on_random_qps():
    rng = np.random.default_rng(20181114)
    exact = ExactQPSolver()
    infeasible = feasible = 0
    for trial in range(300):
        qp = random_qp(rng, trial)
        x, eta, it = solve_least_violation(qp)
        assert it >= 0
        assert np.all(x >= qp.lower) and np.all(x <= qp.upper)
        sol = exact.solve(qp)
        np.testing.assert_allclose(x, sol.x, rtol=0, atol=1e-8)
        # stage 1: the same task-space point C x as SciPy's bounded least squares
        np.testing.assert_allclose(qp.C @ x, qp.C @ least_violation(qp), rtol=0, atol=1e-10)
        if is_infeasible(qp):
            infeasible += 1
            assert sol.infeasible
        else:  # a feasible QP: stage 2 is the QP itself, and η its multipliers
            feasible += 1
            assert qp.kkt_residual(x, eta) < 1e-9
    assert infeasible >= 100 and feasible >= 50  # both kinds were drawn


def random_block_qp(rng: np.random.Generator, trial: int, rows: tuple[int, ...], cols: tuple[int, ...]) -> QP:
    """As :func:`random_qp`, with blocks of any row count: 6 (a pose task), 3, or 9 rows on 14 joints (two
    arms a relative task couples); rows mixed in scale as metres and radians are."""
    n, m = sum(cols), sum(rows)
    C = np.zeros((m, n))
    r0 = c0 = 0
    for r, c in zip(rows, cols, strict=True):
        C[r0 : r0 + r, c0 : c0 + c] = rng.normal(size=(r, c)) * rng.choice([0.2, 1.0], size=(r, 1))
        if trial % 3 == 0:
            C[r0 : r0 + r, c0 + c - 1] = 0.0
        if trial % 5 == 0:
            C[r0 : r0 + r, c0 + 1] = 2.0 * C[r0 : r0 + r, c0 + 2]
        r0, c0 = r0 + r, c0 + c
    lo, hi = -rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 2.0, n)
    if trial % 4 == 0:
        lo[3] = hi[3] = 0.3
    h = C @ rng.uniform(lo, hi) + rng.normal(size=m) * rng.choice([0.0, 0.01, 0.3, 1.0, 5.0, 50.0])
    return QP(np.diag(rng.uniform(0.5, 2.0, n)), rng.normal(size=n), C, h, lo, hi,
              blocks=tuple(np.cumsum((0,) + cols)), task_blocks=tuple(np.cumsum((0,) + rows)))  # fmt: skip


@pytest.mark.parametrize("rows, cols", [((6, 6), (7, 7)), ((6, 3), (7, 7)), ((9,), (14,)), ((6,), (6,))])
def test_least_violation_kernel_matches_the_exact_solver_on_blocks_of_any_row_count(rows, cols):
    rng = np.random.default_rng(sum(rows) * 100 + sum(cols))
    exact = ExactQPSolver()
    infeasible = feasible = 0
    for trial in range(120):
        qp = random_block_qp(rng, trial, rows, cols)
        x, eta, it = solve_least_violation(qp)
        assert it >= 0
        assert np.all(x >= qp.lower) and np.all(x <= qp.upper)
        np.testing.assert_allclose(x, exact.solve(qp).x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(qp.C @ x, qp.C @ least_violation(qp), rtol=0, atol=1e-10)
        if is_infeasible(qp):
            infeasible += 1
        else:
            feasible += 1
            assert qp.kkt_residual(x, eta) < 1e-9
    assert infeasible >= 30 and feasible >= 10  # both kinds were drawn


def test_least_violation_kernel_answers_a_point_box_and_a_tip_that_does_not_move():
    C = np.zeros((3, 3))
    C[:, 0] = [1.0, 0.0, 0.0]
    qp = QP(np.diag([1.0, 2.0, 4.0]), np.array([0.0, -1.0, 8.0]), C, np.array([5.0, 1.0, 0.0]),
            np.array([-1.0, -3.0, -1.0]), np.array([1.0, 3.0, 1.0]), blocks=(0, 3))  # fmt: skip
    x, _, it = solve_least_violation(qp)
    # x₀ as near 5 as the box allows; x₁, x₂ do not move C x: each minimises its own objective in its box
    assert it >= 0
    np.testing.assert_allclose(x, [1.0, 0.5, -1.0], rtol=0, atol=1e-14)


@pytest.fixture(scope="module")
def hard_task():
    """The pentagram in 3.5 s instead of 4: about a fifth of its instants are infeasible."""
    task = paper_pentagram(duration=3.5)
    return task, simulate(task, None, "exact", SimulationOptions(duration=1.4))


def test_controller_answers_infeasible_instants_of_a_real_task_in_compiled_code(hard_task):
    task, ref = hard_task
    exact = ExactQPSolver()
    ctl = Controller(task)
    n_infeasible = n_apart = 0
    for i in range(len(ref.t)):
        x = ctl.step(ref.t[i], ref.q[i].copy(), ref.dq[i].copy())
        qp = build_qp(task, SchemeSettings(), ref.t[i], ref.q[i], ref.dq[i])
        sol = exact.solve(qp)
        assert (ctl.last_status == SolveStatus.INFEASIBLE) == sol.infeasible, i
        if not sol.infeasible:
            np.testing.assert_allclose(x, sol.x, rtol=0, atol=1e-9)
            continue
        n_infeasible += 1
        np.testing.assert_allclose(x, well_posed_reference(qp), rtol=0, atol=1e-8)
        assert qp.task_residual(x) <= qp.task_residual(sol.x) + 1e-12 * (1 + np.linalg.norm(qp.h))
        if np.abs(x - sol.x).max() > 1e-8:
            # DAQP's stage 2 solves C x = r* on the boundary of the reachable set, where its tolerance leaves
            # C x − r* ≈ 1e-12 and the thin feasible set lets x move ~1e-7: its violation is then larger
            n_apart += 1
            assert qp.task_residual(sol.x) > qp.task_residual(x), i
    assert ctl.fallbacks == 0  # no step left compiled code
    assert n_infeasible >= 0.2 * len(ref.t)
    assert n_apart <= 0.05 * n_infeasible


def test_controller_leaves_the_rescue_when_the_qp_is_feasible_again(hard_task):
    """After a run of infeasible instants the controller's answers are the exact solver's again, owned by the caller."""
    task, ref = hard_task
    ctl = Controller(task)
    kept = []
    for i in range(len(ref.t)):
        kept.append((ctl.step(ref.t[i], ref.q[i].copy(), ref.dq[i].copy()), ctl.last_status))
    statuses = [s for _, s in kept]
    back = [i for i in range(1, len(statuses)) if statuses[i - 1] == SolveStatus.INFEASIBLE
            and statuses[i] == SolveStatus.SOLVED]  # fmt: skip
    assert back  # the task does return to feasible instants
    exact = ExactQPSolver()
    for i in back:
        qp = build_qp(task, SchemeSettings(), ref.t[i], ref.q[i], ref.dq[i])
        np.testing.assert_allclose(kept[i][0], exact.solve(qp).x, rtol=0, atol=1e-9)
    assert len({id(x) for x, _ in kept}) == len(kept)  # every step returned its own array
    i = statuses.index(SolveStatus.INFEASIBLE)
    rd, drd, ddrd = (a[0] for a in task.sample_paths(np.array([ref.t[i]])))
    buf = np.empty(task.system.n_joints)
    assert ctl.step_reference(ref.q[i].copy(), ref.dq[i].copy(), rd, drd, ddrd, out=buf) is buf
    assert ctl.last_status == SolveStatus.INFEASIBLE
    np.testing.assert_allclose(buf, kept[i][0], rtol=0, atol=1e-9)
