"""AvoidingController: the barrier rows in the compiled step, against Controller, the exact solver and the margin."""

import os

import numpy as np
import pytest

from ndso.collision import (
    AvoidanceSettings,
    AvoidingController,
    Box,
    CollisionModel,
    Plane,
    Sphere,
    avoidance_rows,
    measure,
    with_rows,
)
from ndso.collision.controller import _barrier_rows, _points
from ndso.collision.distance import LinkPoints
from ndso.collision.points import link_points
from ndso.collision.rows import BarrierParams, barrier_rows, collision_scratch
from ndso.config import build_experiment, load_experiment
from ndso.controller import Controller
from ndso.exceptions import ConfigError, ShapeError
from ndso.robot.kernels import Chains
from ndso.scheme import QP, build_qp
from ndso.solvers import ExactQPSolver, SolveStatus
from ndso.solvers.dual_newton_rows import DualNewtonRowsSolver
from ndso.tasks import paper_pentagram

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CROSSING_AVOID = os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml")
DT = 1e-3


def _advance(q, dq, x):
    """θ̈ held over one period (the sampled-data plant)."""
    return q + DT * dq + 0.5 * DT * DT * x, dq + DT * x


def test_the_steps_rows_are_barrier_rows():
    """The step's own chain points, broad phase and link–link terms give barrier_rows' rows, in its order."""
    exp = load_experiment(CROSSING_AVOID)
    system = exp.task.system
    obstacles = [Sphere(np.array([0.0, 0.3, 1.0]), 0.1, "ball"), Plane(np.array([0.0, 0.0, 1.0]), 0.2, "table"),
                 Box(np.array([0.0, -0.4, 0.8]), np.array([0.1, 0.1, 0.2]), name="crate")]  # fmt: skip
    model = CollisionModel(system, obstacles=obstacles)
    params = BarrierParams(0.05, 0.6, 20.0, 100.0)
    rng = np.random.default_rng(5)
    n, q_pairs = system.n_joints, len(model.pairs)
    counts = []
    for _ in range(50):
        q = exp.task.q0 + 0.5 * rng.normal(size=n)
        dq = rng.normal(size=n)
        a = (np.empty((q_pairs, n)), np.empty(q_pairs), np.empty(q_pairs, np.int64))
        b = (np.empty((q_pairs, n)), np.empty(q_pairs), np.empty(q_pairs, np.int64))
        p = barrier_rows(system.chains, model.geometry, params, q, dq, collision_scratch(model), *a)
        p2 = _barrier_rows(system.chains, model.geometry, params, q, dq, collision_scratch(model), *b,
                           np.zeros((5 * n + system.n_arms + 1, 3)), np.zeros((4, 4)), np.zeros((4, 4)))  # fmt: skip
        assert p2 == p
        assert np.array_equal(a[2][:p], b[2][:p])
        assert np.max(np.abs(a[0][:p] - b[0][:p]), initial=0.0) < 1e-12
        assert np.max(np.abs(a[1][:p] - b[1][:p]), initial=0.0) < 1e-9 * (1.0 + np.max(np.abs(a[1][:p]), initial=0.0))
        counts.append(p)
    assert max(counts) > 5


def test_the_step_builds_its_rows_from_the_plain_steps_kinematics_bit_for_bit():
    """The rows of a step (chain points from the plain step's frames and hands) are _barrier_rows' own, exactly."""
    exp = load_experiment(CROSSING_AVOID)
    task, system = exp.task, exp.task.system
    model = CollisionModel(system, obstacles=[Sphere(np.array([0.0, 0.3, 1.0]), 0.1, "ball")])
    settings = AvoidanceSettings(margin=0.05, influence=0.6)
    params = BarrierParams(settings.margin, settings.influence, settings.k1, settings.k2)
    ctl = AvoidingController(task, exp.settings, avoidance=settings, model=model)
    rng = np.random.default_rng(11)
    n, q_pairs = system.n_joints, len(model.pairs)
    counts = []
    for i in range(40):
        q = task.q0 + 0.5 * rng.normal(size=n)
        dq = rng.normal(size=n)
        ctl.step(i * DT, q, dq)
        a = (np.empty((q_pairs, n)), np.empty(q_pairs), np.empty(q_pairs, np.int64))
        p = _barrier_rows(system.chains, model.geometry, params, q, dq, collision_scratch(model), *a,
                          np.zeros((5 * n + system.n_arms + 1, 3)), np.zeros((4, 4)), np.zeros((4, 4)))  # fmt: skip
        assert ctl.last_rows == p
        assert np.array_equal(ctl._pair_out[:p], a[2][:p])
        assert np.array_equal(ctl._A[:p], a[0][:p]) and np.array_equal(ctl._b[:p], a[1][:p])
        counts.append(p)
    assert max(counts) > 5


def test_without_close_pairs_the_step_is_controllers_bit_for_bit():
    exp = load_experiment(CROSSING_AVOID)
    task = exp.task
    plain = Controller(task, exp.settings)
    near = AvoidanceSettings(margin=0.05, influence=0.1)
    avoid = AvoidingController(task, exp.settings, avoidance=near, model=exp.collision.model)
    n = task.system.n_joints
    q, dq, x, y = task.q0.copy(), np.zeros(n), np.empty(n), np.empty(n)
    for i in range(600):  # no pair is within 0.1 m for the first 0.6 s
        plain.step(i * DT, q, dq, out=x)
        avoid.step(i * DT, q, dq, out=y)
        assert avoid.last_rows == 0
        assert np.array_equal(x, y), i
        q, dq = _advance(q, dq, x)
    # and on a task with no pair at all in range (one arm, its self pairs far apart)
    pent = paper_pentagram()
    plain, avoid = Controller(pent), AvoidingController(pent)
    q, dq = pent.q0.copy(), np.zeros(pent.system.n_joints)
    for i in range(300):
        a, b = plain.step(i * DT, q, dq), avoid.step(i * DT, q, dq)
        assert avoid.last_rows == 0 and np.array_equal(a, b)
        q, dq = _advance(q, dq, a)


def test_crossing_arms_closed_loop_keeps_the_margin_and_matches_the_exact_solver():
    """The crossing driven by AvoidingController: d ≥ d_safe − 1e-6 m; θ̈ = the exact solver's with the rows."""
    exp = load_experiment(CROSSING_AVOID)
    task, model, settings = exp.task, exp.collision.model, exp.collision.settings
    ctl = AvoidingController(task, exp.settings, avoidance=settings, model=model)
    exact = ExactQPSolver()
    n = task.system.n_joints
    q, dq, x = task.q0.copy(), np.zeros(n), np.empty(n)
    d_min, compared, compared_bound, infeasible, worst = np.inf, 0, 0, 0, 0.0
    for i in range(3000):
        t = i * DT
        before = ctl.fallbacks
        ctl.step(t, q, dq, out=x)
        compiled = ctl.fallbacks == before
        if ctl.last_status == SolveStatus.INFEASIBLE:
            infeasible += 1
            assert ctl.last_violations  # what was given up is named
        if ctl.last_rows and compiled and (ctl.last_rows_bound or i % 20 == 0):
            rows = avoidance_rows(task.system, model, q, dq, settings)
            assert rows.n_rows == ctl.last_rows
            ref = exact.solve(with_rows(build_qp(task, exp.settings, t, q, dq), rows))
            assert ref.status == SolveStatus.SOLVED
            worst = max(worst, float(np.max(np.abs(ref.x - x))))
            compared += 1
            compared_bound += ctl.last_rows_bound
        q, dq = _advance(q, dq, x)
        d_min = min(d_min, float(measure(model, q, np.zeros(n)).d.min()))
    assert worst < 1e-8
    assert compared > 20 and compared_bound > 0 and infeasible > 0
    assert d_min >= settings.margin - 1e-6
    assert d_min < settings.margin + 1e-3  # the rows held the arms at the margin


def test_bad_set_up_is_refused():
    exp = load_experiment(CROSSING_AVOID)
    other = paper_pentagram()
    with pytest.raises(ConfigError, match="another system"):
        AvoidingController(exp.task, exp.settings, model=CollisionModel(other.system))
    with pytest.raises(ConfigError, match="AvoidanceSettings"):
        AvoidingController(exp.task, exp.settings, avoidance={"margin": 0.1})  # type: ignore[arg-type]
    ctl = AvoidingController(exp.task, exp.settings, avoidance=AvoidanceSettings())
    with pytest.raises(ConfigError, match="step"):
        ctl.step_reference(exp.task.q0, np.zeros(14), np.zeros(6), np.zeros(6), np.zeros(6))
    # a state given as lists is the same state; a list that is not one is named
    np.testing.assert_array_equal(ctl.step(0.1, list(exp.task.q0), [0.0] * 14),
                                  AvoidingController(exp.task, exp.settings, avoidance=AvoidanceSettings()).step(
                                      0.1, exp.task.q0.copy(), np.zeros(14)))  # fmt: skip
    with pytest.raises(ShapeError, match="q and dq must have shape"):
        ctl.step(0.1, list(exp.task.q0[:7]), [0.0] * 14)
    with pytest.raises(ShapeError, match="dq must be numeric"):
        ctl.step(0.1, exp.task.q0, ["a"] * 14)


def test_rows_solves_warm_started_by_extrapolation_equal_cold_solves():
    """Ten rows in every QP: where a row binds, θ̈ (warm start extrapolated from the last two rows' solves)
    is the cold compiled solve's and the exact solver's of the step's own QP."""
    spec = load_experiment(CROSSING_AVOID).spec
    spec["paths"]["L"]["waypoints"] = [[0, 0, 0], [0.4, 0.12, 0], [0, 0, 0]]
    spec["paths"]["R"]["waypoints"] = [[0, 0, 0], [-0.4, -0.12, 0], [0, 0, 0]]
    exp = build_experiment(spec)
    task = exp.task
    full = CollisionModel(task.system, link_radius=0.05)
    model = CollisionModel(task.system, pairs=list(full.pairs[:10]), link_radius=0.05)
    ctl = AvoidingController(task, exp.settings, avoidance=AvoidanceSettings(margin=0.05, influence=2.0), model=model)
    exact = ExactQPSolver()
    n = task.system.n_joints
    q, dq, x = task.q0.copy(), np.zeros(n), np.empty(n)
    bound, extrapolated, worst, worst_exact = 0, 0, 0.0, 0.0
    modes = []
    for i in range(1200):
        before = ctl.fallbacks
        ctl.step(i * DT, q, dq, out=x)
        modes.append(ctl.last_rows_bound)
        if ctl.last_rows_bound and ctl.fallbacks == before:
            p = ctl.last_rows
            qp = QP(ctl._W, ctl._d.copy(), ctl._J.copy(), ctl._h.copy(), ctl._lo.copy(), ctl._hi.copy(),
                    A=ctl._A[:p].copy(), b=ctl._b[:p].copy())  # fmt: skip
            cold = DualNewtonRowsSolver().solve(qp)
            assert not cold.fell_back
            worst = max(worst, float(np.max(np.abs(cold.x - x))))
            worst_exact = max(worst_exact, float(np.max(np.abs(exact.solve(qp).x - x))))
            bound += 1
            extrapolated += len(modes) >= 3 and modes[-2] and modes[-3]
        q, dq = _advance(q, dq, x)
    assert bound > 5 and extrapolated > 3
    assert worst < 1e-10 and worst_exact < 1e-10


def _random_transform(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3] = Q * np.sign(np.linalg.det(Q))
    T[:3, 3] = 0.3 * rng.normal(size=3)
    return T


def test_the_steps_chain_points_by_recursion_equal_the_kinematics_ones_with_prismatic_joints():
    """_points (velocities and J̇θ̇ link to link, O(N)) = link_points (each point's own chain kinematics) on
    random chains of revolute and prismatic joints: positions, Jacobians, Jθ̇ and J̇θ̇."""
    rng = np.random.default_rng(17)
    for _ in range(30):
        sizes = rng.integers(1, 6, size=int(rng.integers(1, 4)))
        n, k = int(sizes.sum()), len(sizes)
        starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        kind = (rng.random(n) < 0.4).astype(np.int64)
        chains = Chains(np.array([_random_transform(rng) for _ in range(n)]), kind,
                        np.array([_random_transform(rng) for _ in range(k)]), 0.1 * rng.normal(size=n),
                        np.array([_random_transform(rng) for _ in range(k)]), starts)  # fmt: skip
        q, dq = rng.normal(size=n), rng.normal(size=n)
        ref = LinkPoints(np.empty((n + k, 3)), np.zeros((n + k, 3, n)), np.empty((n + k, 3)))
        got = LinkPoints(np.empty((n + k, 3)), np.zeros((n + k, 3, n)), np.empty((n + k, 3)))
        link_points(chains, q, dq, ref)
        work = np.zeros((5 * n + k + 1, 3))
        _points(chains, q, dq, got, work, np.zeros((4, 4)), np.zeros((4, 4)))
        assert np.max(np.abs(got.P - ref.P)) < 1e-13
        assert np.max(np.abs(got.J - ref.J)) < 1e-13
        assert np.max(np.abs(got.c - ref.c)) < 1e-12 * (1.0 + np.max(np.abs(ref.c)))
        velocity = np.einsum("prj,j->pr", ref.J, dq)
        assert np.max(np.abs(work[4 * n + 1 :] - velocity)) < 1e-12 * (1.0 + np.max(np.abs(velocity)))


def test_the_avoiding_step_compiles_first_on_a_cold_cache(cold_cache_run):
    """Numba passes the avoiding step's ``_nrt=False`` on to the callees it compiles unless they state the flag, and
    those that allocate (the plain step's rescue, the obstacle and self pairs' terms) do not compile without it: with
    the kernels cached by an earlier plain step this hides, so a fresh process with an empty cache steps first."""
    script = (
        "import numpy as np, ndso\n"
        "from ndso.collision import AvoidanceSettings, AvoidingController, CollisionModel, Sphere\n"
        "task = ndso.tasks.paper_pentagram()\n"
        "model = CollisionModel(task.system, obstacles=[Sphere(np.array([0.0, 0.3, 1.0]), 0.1, 'ball')])\n"
        "ctl = AvoidingController(task, avoidance=AvoidanceSettings(margin=0.05, influence=3.0), model=model)\n"
        "x = ctl.step(0.0, task.q0.copy(), np.zeros(task.system.n_joints))\n"
        "kinds = set(model.geometry.pair_kind[ctl._pair_out[: ctl.last_rows]].tolist())\n"
        "print(ctl.last_rows, len(kinds), bool(np.isfinite(x).all()))\n"
    )
    rows, kinds, finite = cold_cache_run(script).split()
    assert int(rows) > 10 and int(kinds) >= 2 and finite == "True"  # arm–arm and arm–obstacle rows, both kinds
