"""The QP the scheme builds, and every solver's answer to it (KKT, agreement, limits)."""

from dataclasses import replace

import numpy as np
import pytest

from ndso import ConfigError
from ndso.scheme import TABLE2_SETS, SchemeSettings, build_qp
from ndso.solvers import SolveStatus, available_solvers, get_solver, least_violation
from ndso.tasks import paper_pentagram

TASK = paper_pentagram()
QP_SOLVERS = [s for s in available_solvers() if s.startswith("exact")] + ["lvi-pdnn", "dual-newton"]


def random_feasible_qps(n=8, seed=7):
    """QPs at random states, with h made reachable (h = C x0, x0 inside the box) and, for half
    of them, a large d so that some bounds are active at the solution."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        q = TASK.q0 + rng.uniform(-0.3, 0.3, 14)
        dq = rng.uniform(-0.8, 0.8, 14)
        qp = build_qp(TASK, SchemeSettings(), rng.uniform(0, 4), q, dq)
        x0 = rng.uniform(qp.lower, qp.upper) * 0.6
        qp = replace(qp, h=qp.C @ x0, d=qp.d * (30.0 if k % 2 else 1.0))
        out.append(qp)
    return out


def test_qp_terms_match_the_equations():
    rng = np.random.default_rng(3)
    q = TASK.q0 + rng.uniform(-0.1, 0.1, 14)
    dq = rng.uniform(-0.5, 0.5, 14)
    s = SchemeSettings()
    qp = build_qp(TASK, s, 1.3, q, dq)
    f, J, Jd = TASK.system.kinematics(q, dq)
    rd, drd, ddrd = (a[0] for a in TASK.sample_paths(np.array([1.3])))
    np.testing.assert_allclose(qp.d, 8 * dq + 16 * (q - TASK.q0), atol=1e-14)
    np.testing.assert_allclose(qp.h, ddrd - Jd @ dq + 200 * (drd - J @ dq) + 1 * (rd - f), atol=1e-12)
    lim = TASK.stacked_limits
    gap_lo, gap_hi = q - (lim.angle_lower + 0.01), (lim.angle_upper - 0.01) - q
    v_lo = -np.sign(gap_lo) * np.sqrt(2 * 3.0 * np.abs(gap_lo))
    v_hi = np.sign(gap_hi) * np.sqrt(2 * 3.0 * np.abs(gap_hi))
    lo = np.maximum.reduce(
        [lim.acceleration_lower, 20 * (lim.velocity_lower - dq), 400 * (lim.angle_lower + 0.01 - q), 20 * (v_lo - dq)]
    )
    hi = np.minimum.reduce(
        [lim.acceleration_upper, 20 * (lim.velocity_upper - dq), 400 * (lim.angle_upper - 0.01 - q), 20 * (v_hi - dq)]
    )
    np.testing.assert_allclose(qp.lower, lo)
    np.testing.assert_allclose(qp.upper, hi)
    paper = build_qp(TASK, SchemeSettings(braking_deceleration=0.0), 1.3, q, dq)  # the paper's conversion
    np.testing.assert_allclose(
        paper.upper,
        np.minimum.reduce([lim.acceleration_upper, 20 * (lim.velocity_upper - dq), 400 * (lim.angle_upper - 0.01 - q)]),
    )
    np.testing.assert_array_equal(qp.C, J)
    # the four sets of Table 2 are four settings of one scheme
    assert np.all(build_qp(TASK, TABLE2_SETS[1], 1.3, q, dq).d == 0)
    assert np.all(build_qp(TASK, TABLE2_SETS[2], 1.3, q, dq).upper == 1e10)
    np.testing.assert_allclose(build_qp(TASK, TABLE2_SETS[3], 1.3, q, dq).h, ddrd - Jd @ dq, atol=1e-12)


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_solutions_satisfy_kkt(solver):
    slv = get_solver(solver)
    n_active = 0
    for qp in random_feasible_qps():
        sol = slv.solve(qp)
        assert not sol.infeasible
        assert sol.kkt < 1e-8, sol.kkt
        assert sol.status is SolveStatus.SOLVED and not sol.fell_back, sol  # answered by the solver itself
        assert np.all(sol.x >= qp.lower) and np.all(sol.x <= qp.upper)
        n_active += int(np.sum((sol.x <= qp.lower + 1e-9) | (sol.x >= qp.upper - 1e-9)))
    assert n_active > 0  # the set exercises active bounds


def test_network_equilibrium_matches_exact_solution():
    net, exact = get_solver("lvi-pdnn"), get_solver("exact")
    for qp in random_feasible_qps(seed=11):
        np.testing.assert_allclose(net.solve(qp).x, exact.solve(qp).x, atol=1e-6, rtol=0)


def test_pinv_is_the_unconstrained_qp_solution():
    qp = random_feasible_qps(1)[0]
    x = get_solver("pinv").solve(qp).x
    unbounded = replace(qp, lower=-1e10 * np.ones(14), upper=1e10 * np.ones(14))
    np.testing.assert_allclose(x, get_solver("exact").solve(unbounded).x, atol=1e-8)


def test_infeasible_qp_keeps_the_box_and_minimises_violation():
    qp = random_feasible_qps(1)[0]
    qp = replace(qp, h=qp.h + 50.0)  # far beyond what the box allows
    sol = get_solver("exact").solve(qp)
    assert sol.infeasible
    assert np.all(sol.x >= qp.lower) and np.all(sol.x <= qp.upper)
    best = qp.task_residual(least_violation(qp))
    assert qp.task_residual(sol.x) <= best * (1 + 1e-9) + 1e-12
    net = get_solver("lvi-pdnn", max_steps=20000).solve(qp)
    assert np.all(net.x >= qp.lower) and np.all(net.x <= qp.upper) and np.all(np.isfinite(net.x))
    assert net.infeasible and net.status is SolveStatus.NOT_CONVERGED


def test_perturbation_is_seeded_and_bounded():
    from ndso.solvers import Perturbation

    a, b, c = Perturbation(20, 5), Perturbation(20, 5), Perturbation(20, 6)
    Da, Sa = a.matrices(1.234)
    Db, Sb = b.matrices(1.234)
    assert np.array_equal(Da, Db) and np.array_equal(Sa, Sb)
    assert not np.array_equal(Da, c.matrices(1.234)[0])
    assert np.abs(Da).max() <= 0.5 and set(np.unique(a.D_freq)) <= {1, 2, 3, 4, 5}
    assert set(np.unique(a.D_amp)) <= set(range(-5, 6)) and set(np.unique(a.D_sin)) <= {0, 1}


def test_bad_solver_and_settings_are_rejected():
    with pytest.raises(ConfigError, match=r"unknown solver 'daq'; available: lvi-pdnn, .*exact:daqp"):
        get_solver("daq")
    with pytest.raises(ConfigError, match="unknown qpsolvers backend 'nope'; installed"):
        get_solver("exact:nope")
    with pytest.raises(ConfigError, match="gamma must be a positive"):
        get_solver("lvi-pdnn", gamma=0)
    with pytest.raises(ConfigError, match="bad options"):
        get_solver("pinv", gamma=3)
    for bad in ({"alpha": 0}, {"beta": -1}, {"rho_v": -2}, {"alpha": float("nan")}):
        with pytest.raises(ConfigError):
            SchemeSettings(**bad)
    with pytest.raises(ConfigError, match="unknown scheme settings"):
        SchemeSettings().replace(alfa=1)


def test_dual_newton_uses_the_qps_own_blocks_for_unequal_arms():
    """Arms of 7 and 5 joints: the compiled solver must follow the QP's blocks, not guess them."""
    from ndso.limits import JointLimits
    from ndso.paths import WaypointPath
    from ndso.robot import MultiArm, pa10_chain
    from ndso.task import Task
    from tests.conftest import random_chain

    rng = np.random.default_rng(9)
    arms = MultiArm([pa10_chain("A"), random_chain(rng, 5, "B")])
    q0 = np.concatenate([TASK.q0[:7], rng.uniform(-0.5, 0.5, 5)])
    f0 = arms.positions(q0)
    paths = [WaypointPath(np.tile(f0[3 * k : 3 * k + 3], (2, 1)), 1.0) for k in range(2)]
    lims = [JointLimits.uniform(-3 * np.ones(n), 3 * np.ones(n), 1.5, 6.0, name=a) for n, a in ((7, "A"), (5, "B"))]
    task = Task(arms, paths, lims, q0)
    qp = build_qp(task, SchemeSettings(), 0.2, q0, rng.uniform(-0.2, 0.2, 12))
    assert qp.blocks == (0, 7, 12)
    qp = replace(qp, h=qp.C @ rng.uniform(qp.lower, qp.upper))
    sol = get_solver("dual-newton").solve(qp)
    assert sol.status is SolveStatus.SOLVED and not sol.fell_back
    np.testing.assert_allclose(sol.x, get_solver("exact").solve(qp).x, atol=1e-8)
    unblocked = replace(qp, blocks=None)
    fell = get_solver("dual-newton").solve(unblocked)
    assert fell.fell_back and fell.status is SolveStatus.SOLVED
