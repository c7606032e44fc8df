"""Property-based and degenerate-state tests: limits, feasibility, determinism, hostile files."""

from dataclasses import replace
from importlib import resources

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ndso import NDSOError
from ndso.config import build_experiment, load_yaml, validate_experiment
from ndso.paths import WaypointPath
from ndso.robot import MultiArm, pa10_chain, paper_limits
from ndso.scheme import SchemeSettings, build_qp
from ndso.simulation import SimulationOptions, simulate
from ndso.solvers import SolveStatus, get_solver, least_violation
from ndso.task import Task
from ndso.tasks import paper_pentagram

TASK = paper_pentagram()
LIM = TASK.stacked_limits
QP_SOLVERS = ["exact", "dual-newton"]
FAST = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

seeds = st.integers(0, 2**32 - 1)


def random_state(seed: int, spread: float = 1.0):
    """A state anywhere inside (and, for spread > 1, beyond) the limits."""
    rng = np.random.default_rng(seed)
    mid, half = (LIM.angle_lower + LIM.angle_upper) / 2, (LIM.angle_upper - LIM.angle_lower) / 2
    q = mid + spread * half * rng.uniform(-1, 1, 14)
    dq = spread * 1.5 * rng.uniform(-1, 1, 14)
    return rng, q, dq


def random_settings(rng, decades: float = 2.0) -> SchemeSettings:
    """Gains spread over ±``decades`` around the paper's (log-uniform)."""

    def around(v):
        return float(v * 10 ** rng.uniform(-decades, decades))

    return SchemeSettings(
        alpha=around(4), beta=around(4), rho_p=around(1), rho_v=around(200), lambda_v=around(20), lambda_p=around(400)
    )


@FAST
@given(seeds, st.floats(1.0, 1.5))
def test_crossed_bounds_collapse_inside_acceleration_limits(seed, spread):
    rng, q, dq = random_state(seed, spread)
    qp = build_qp(TASK, random_settings(rng), rng.uniform(0, 4), q, dq)
    assert np.all(qp.lower <= qp.upper)
    assert np.all(qp.lower >= LIM.acceleration_lower) and np.all(qp.upper <= LIM.acceleration_upper)
    assert np.all(np.isfinite(qp.d)) and np.all(np.isfinite(qp.h))


@FAST
@given(seeds, st.floats(0.5, 1.3))
def test_answers_stay_in_the_box(seed, spread):
    rng, q, dq = random_state(seed, spread)
    qp = build_qp(TASK, random_settings(rng), rng.uniform(0, 4), q, dq)
    for name in QP_SOLVERS:
        x = get_solver(name).solve(qp).x
        assert np.all(np.isfinite(x)), name
        assert np.all(x >= qp.lower - 1e-12) and np.all(x <= qp.upper + 1e-12), name
    net = get_solver("lvi-pdnn", max_steps=5000).solve(qp).x
    assert np.all(net >= qp.lower) and np.all(net <= qp.upper)


@FAST
@given(seeds)
def test_feasible_qps_kkt_and_agreement(seed):
    """Exact solvers always; the network whenever it reports convergence.

    The network's convergence time grows with the size of the multipliers η and with
    1/σ_min(J)², so at extreme gains or near-singular states it can stop at its step cap; its
    status then says "not converged" (checked). Near the paper's operating point it converges:
    tests/test_scheme_solvers.py::test_network_equilibrium_matches_exact_solution.
    """
    rng, q, dq = random_state(seed, 0.8)
    qp = build_qp(TASK, random_settings(rng), rng.uniform(0, 4), q, dq)
    x0 = rng.uniform(qp.lower, qp.upper)
    qp = replace(qp, h=qp.C @ x0)  # feasible by construction
    sols = {name: get_solver(name).solve(qp) for name in QP_SOLVERS}
    for name, sol in sols.items():
        assert not sol.infeasible and sol.kkt < 1e-8, (name, sol.kkt)
    np.testing.assert_allclose(sols["dual-newton"].x, sols["exact"].x, atol=1e-7)
    net = get_solver("lvi-pdnn").solve(qp)
    assert net.status in (SolveStatus.SOLVED, SolveStatus.NOT_CONVERGED)
    if net.status is SolveStatus.SOLVED:
        np.testing.assert_allclose(net.x, sols["exact"].x, atol=1e-6)
    else:  # the status is truthful: a network that stopped early is not at the solution
        assert net.kkt > 1e-10


@FAST
@given(seeds, st.floats(5.0, 500.0))
def test_infeasible_answers_minimise_violation(seed, push):
    rng, q, dq = random_state(seed, 0.8)
    qp = build_qp(TASK, SchemeSettings(), rng.uniform(0, 4), q, dq)
    qp = replace(qp, h=qp.h + push * rng.uniform(-1, 1, 6))
    best = qp.task_residual(least_violation(qp))
    for name in QP_SOLVERS:
        sol = get_solver(name).solve(qp)
        assert np.all(sol.x >= qp.lower - 1e-12) and np.all(sol.x <= qp.upper + 1e-12)
        assert qp.task_residual(sol.x) <= best * (1 + 1e-7) + 1e-9, name
        if best > 1e-6:
            assert sol.infeasible, name


def _one_arm_hold(q0, dq0, duration):
    arm = MultiArm([pa10_chain("L")])
    p0 = arm.positions(q0)
    hold = WaypointPath(np.tile(p0, (2, 1)), duration)
    return Task(arm, [hold], [paper_limits("table1")["L"]], q0, dq0)


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 5), st.floats(1.0, 6.0), st.floats(0.3, 1.45), st.sampled_from([1.0, -1.0]))
def test_joint_heading_for_its_limit_stops_inside(joint, room, speed, side):
    """A joint moving towards a limit at up to 1.45 rad/s, from where it can stop braking at
    a_b = 3 rad/s² (gap ≥ ϑ + v²/(2 a_b), ``room`` times that braking distance), never passes it."""
    lim = paper_limits("table1")["L"]
    gap = 0.01 + room * speed**2 / (2 * 3.0)
    q0 = np.array([0.0, -np.pi / 4, 0.0, np.pi / 2, 0.0, -np.pi / 6, 0.0])
    bound = lim.angle_upper[joint] if side > 0 else lim.angle_lower[joint]
    if not lim.angle_lower[joint] < bound - side * gap < lim.angle_upper[joint]:
        return  # the joint's range is too short for this start
    q0[joint] = bound - side * gap
    dq0 = np.zeros(7)
    dq0[joint] = side * speed
    task = _one_arm_hold(q0, dq0, 0.6)
    for solver in ("exact", "lvi-pdnn"):
        res = simulate(task, None, solver)
        assert res.metrics.max_limit_excess.angle <= 1e-9, solver
        assert res.metrics.max_limit_excess.acceleration <= 1e-9, solver


def test_degenerate_states():
    # arm stretched straight up: singular Jacobian
    stretched = np.zeros(14)
    stretched[3] = stretched[10] = 1.0  # joint 4 must stay inside [1, 3]
    stretched[7] = -np.pi / 2
    for q in (stretched, TASK.q0):
        for gains in ({}, {"alpha": 1e6, "beta": 1e6, "rho_p": 1e8, "rho_v": 1e8}, {"alpha": 1e-9, "beta": 1e-9}):
            qp = build_qp(TASK, SchemeSettings(**gains), 0.3, q, np.zeros(14))
            for name in QP_SOLVERS + ["pinv"]:
                x = get_solver(name).solve(qp).x
                assert np.all(np.isfinite(x)), (name, gains)
                if name != "pinv":
                    assert np.all(x >= qp.lower - 1e-12) and np.all(x <= qp.upper + 1e-12)
    # joints starting exactly on a limit, a zero-length stroke, a very short run, huge gains
    lim = paper_limits("table1")["L"]
    q0 = np.array([lim.angle_upper[0], -np.pi / 4, 0, lim.angle_lower[3], 0, -np.pi / 6, 0])
    arm = MultiArm([pa10_chain("L")])
    p0 = arm.positions(q0)
    path = WaypointPath(p0 + np.array([[0, 0, 0], [0, 0, 0], [0.01, 0, 0], [0, 0, 0]]), 0.01)
    task = Task(arm, [path], [lim], q0)
    for s in (SchemeSettings(), SchemeSettings(alpha=1e4, beta=1e4, rho_v=1e5, rho_p=1e6)):
        for solver in ("exact", "dual-newton", "lvi-pdnn", "pinv"):
            res = simulate(task, s, solver, SimulationOptions(record_dt=1e-3, control_dt=1e-3))
            # solver_error is NaN by contract where a fallback has no multipliers; all else is finite
            assert all(
                np.all(np.isfinite(res.series[k])) for k in ("q", "dq", "ddq", "r", "lower", "upper", "residual")
            )
            if solver != "pinv":
                assert res.metrics.max_limit_excess.acceleration <= 1e-9


def test_runs_are_deterministic():
    opt = SimulationOptions(duration=0.1)
    for solver in ("lvi-pdnn", "dual-newton", "exact"):
        a, b = simulate(TASK, None, solver, opt), simulate(TASK, None, solver, opt)
        for key in a.series:
            assert np.array_equal(a.series[key], b.series[key]), (solver, key)


GOOD = resources.files("ndso.experiments").joinpath("4.2.yaml").read_text(encoding="utf-8")


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=300))
def test_file_loader_fuzz(text):
    try:
        build_experiment(validate_experiment(load_yaml(text=text, name="fuzz.yaml")))
    except NDSOError:
        pass


@settings(max_examples=150, deadline=None)
@given(st.integers(0, len(GOOD) - 1), st.integers(0, 12), st.text(max_size=12))
def test_file_loader_fuzz_mutations(pos, cut, insert):
    """A shipped file with a random cut and insertion: a valid experiment or one of our errors."""
    text = GOOD[:pos] + insert + GOOD[pos + cut :]
    try:
        build_experiment(validate_experiment(load_yaml(text=text, name="mutated.yaml")))
    except NDSOError as exc:
        assert "mutated.yaml" in str(exc)


def test_wrong_types_are_named_with_line():
    bad = GOOD.replace("rho_v: 100", "rho_v: fast")
    with pytest.raises(NDSOError, match=r"bad.yaml:\d+: scheme.rho_v"):
        validate_experiment(load_yaml(text=bad, name="bad.yaml"))
    bad = GOOD.replace("duration: 2.0, record_dt", "duration: -2.0, record_dt")
    with pytest.raises(NDSOError, match=r"bad.yaml:\d+: simulation.duration must be positive"):
        validate_experiment(load_yaml(text=bad, name="bad.yaml"))
