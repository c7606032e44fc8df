"""Closed-loop runs: network vs exact solver, determinism, fast paths, bad input."""

import numpy as np
import pytest

from ndso import ConfigError, IntegrationError, ShapeError
from ndso.simulation import SimulationOptions, simulate
from ndso.task import Task
from ndso.tasks import paper_pentagram

TASK = paper_pentagram()
#: the fine-step reference of the network: explicit Euler at 1 µs, kinematics every step
FINE = {"network_integrator": "euler", "network_dt": 1e-6, "kin_every": 1}


@pytest.fixture(scope="module")
def network_run():
    return simulate(TASK, None, "lvi-pdnn", **FINE)


def test_network_and_exact_solver_agree_on_final_state(network_run):
    exact = simulate(TASK, None, "exact", SimulationOptions(control_dt=2e-5, record_dt=1e-3))
    assert np.max(np.abs(network_run.q[-1] - exact.q[-1])) < 1e-5
    # and the closed loop did its job
    m = network_run.metrics
    assert m.max_abs_drift_rad < 6.2e-3 and m.max_error_m < 6e-4


def test_limits_hold_after_integration(network_run):
    assert network_run.metrics.max_limit_excess.max() <= 1e-9
    assert np.all(network_run.ddq >= network_run.lower - 1e-12)
    assert np.all(network_run.ddq <= network_run.upper + 1e-12)


def test_a_target_already_reached_gives_no_motion():
    from ndso.paths import WaypointPath

    f0 = TASK.system.positions(TASK.q0)
    still = [WaypointPath(np.tile(f0[3 * k : 3 * k + 3], (2, 1)), 0.05) for k in range(2)]
    task = Task(TASK.system, still, TASK.limits, TASK.q0)
    for solver in ("lvi-pdnn", "exact", "pinv"):
        res = simulate(task, None, solver, SimulationOptions(duration=0.05))
        assert np.max(np.abs(res.q - TASK.q0)) < 1e-12 and np.max(np.abs(res.ddq)) < 1e-10


def test_perturbed_run_is_bit_for_bit_repeatable():
    opt = SimulationOptions(duration=0.05)
    a = simulate(TASK, None, "lvi-pdnn-perturbed", opt, seed=3)
    b = simulate(TASK, None, "lvi-pdnn-perturbed", opt, seed=3)
    c = simulate(TASK, None, "lvi-pdnn-perturbed", opt, seed=4)
    for key in ("q", "dq", "ddq", "r"):
        assert np.array_equal(a.series[key], b.series[key])
    assert not np.array_equal(a.ddq, c.ddq)


def test_save_load_and_csv_round_trip(tmp_path, network_run):
    from ndso.result import SimulationResult

    network_run.save(tmp_path / "r.npz")
    back = SimulationResult.load(tmp_path / "r.npz")
    for key in network_run.series:
        assert np.array_equal(back.series[key], network_run.series[key])
    assert back.metrics == network_run.metrics and back.config == network_run.config
    network_run.to_csv(tmp_path / "r.csv")
    data = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    assert np.array_equal(data["Lq4"], network_run.q[:, 3])


def test_bad_input_is_rejected():
    with pytest.raises(ConfigError, match="duration T"):
        SimulationOptions(duration=0)
    with pytest.raises(ConfigError, match="control_dt"):
        SimulationOptions(control_dt=-1e-3)
    with pytest.raises(ConfigError, match="one path per arm"):
        Task(TASK.system, TASK.paths[:1], TASK.limits, TASK.q0)
    with pytest.raises(ShapeError, match="cover 6 joints"):
        from ndso import JointLimits

        lim6 = JointLimits.uniform([-1] * 6, [1] * 6, 1.5, 6, name="L")
        Task(TASK.system, TASK.paths, [lim6, TASK.limits[1]], TASK.q0)
    q_nan = TASK.q0.copy()
    q_nan[2] = np.nan
    with pytest.raises(ShapeError, match="finite"):
        Task(TASK.system, TASK.paths, TASK.limits, q_nan)
    with pytest.raises(ShapeError, match=r"shape \(14\)"):
        Task(TASK.system, TASK.paths, TASK.limits, TASK.q0[:7])
    from ndso.scheme import SchemeSettings, build_qp

    with pytest.raises(ShapeError, match="finite"):
        build_qp(TASK, SchemeSettings(), 0.0, q_nan, np.zeros(14))
    with pytest.raises(ConfigError, match="unknown solver"):
        simulate(TASK, None, "lvi")
    with pytest.raises(ConfigError, match=r"network_dt = 2e-05 s is too long for explicit Euler"):
        simulate(TASK, None, "lvi-pdnn", SimulationOptions(duration=0.1), network_integrator="euler", network_dt=2e-5)
    with pytest.raises(ConfigError, match="unknown network_integrator 'rk4'; use one of euler, backward-euler, bdf2"):
        simulate(TASK, None, "lvi-pdnn", network_integrator="rk4")


def test_options_refuse_a_record_dt_that_would_hide_failures():
    """Outcomes are judged on the recorded samples: record_dt at most MAX_RECORD_DT and the run's duration."""
    from ndso.simulation import MAX_RECORD_DT

    assert MAX_RECORD_DT == 0.01
    SimulationOptions(record_dt=MAX_RECORD_DT)  # the bound itself is fine
    coarse = r"record_dt = 0.02 s is coarser than ndso.simulation.MAX_RECORD_DT = 0.01 s: outcomes are judged on"
    with pytest.raises(ConfigError, match=coarse):
        SimulationOptions(record_dt=0.02)
    with pytest.raises(ConfigError, match=r"record_dt = 0.008 s is coarser than the run's duration 0.005 s"):
        SimulationOptions(duration=0.005, record_dt=0.008)
    short = paper_pentagram(duration=0.004)
    with pytest.raises(ConfigError, match=r"coarser than the run's duration 0.004 s"):
        simulate(short, None, "exact", SimulationOptions(record_dt=0.005))


def test_a_too_long_explicit_euler_step_is_refused_before_the_first_step():
    """A refused setting, not a divergence: ConfigError at t = 0, before any step or progress report."""
    from ndso.network.integrate import euler_rate_at_start
    from ndso.scheme import SchemeSettings

    safe = 2.0 / euler_rate_at_start(TASK, SchemeSettings(), 1e5)  # γ(2 + ‖J‖_F²) at θ(0), the default γ
    assert 1e-6 < safe < 1e-4  # the fine-step reference's 1 µs is stable there, 100 µs is not
    reports = []
    with pytest.raises(ConfigError, match=r"network_dt = 0.0001 s is too long for explicit Euler at t = 0.0000 s: .*"
                                          rf"use network_dt < {safe:.2g} s") as info:
        simulate(TASK, None, "lvi-pdnn", SimulationOptions(duration=0.1), lambda f, t: reports.append(t),
                 network_integrator="euler", network_dt=1e-4)  # fmt: skip
    assert not isinstance(info.value, IntegrationError) and reports == []


def test_an_explicit_euler_step_refused_during_the_run_is_a_config_error(monkeypatch):
    """The check after each compiled chunk of steps (here the check at t = 0 is skipped, so it is the
    first chunk's end that refuses the step) is a ConfigError too, not a divergence."""
    import re

    import ndso.network.integrate

    monkeypatch.setattr(ndso.network.integrate, "check_euler_step", lambda *a: None)
    with pytest.raises(ConfigError, match=r"network_dt = 0.0001 s is too long for explicit Euler at t = ") as info:
        simulate(TASK, None, "lvi-pdnn", SimulationOptions(duration=0.1), network_integrator="euler", network_dt=1e-4)
    assert not isinstance(info.value, IntegrationError)
    assert 0.0 < float(re.search(r"at t = ([0-9.]+) s", str(info.value)).group(1)) < 0.1  # after steps, within T


def test_fast_network_integration_matches_the_fine_step_reference(network_run):
    """Euler at 5 µs with kinematics every 20 steps vs Euler at 1 µs with kinematics every step."""
    fast = simulate(TASK, None, "lvi-pdnn", network_integrator="euler", network_dt=5e-6, kin_every=20)
    assert np.max(np.abs(fast.q[-1] - network_run.q[-1])) < 1e-6
    assert np.max(np.abs(fast.q - network_run.q)) < 1e-5
    assert np.max(np.abs(fast.ddq - network_run.ddq)) < 1e-2


@pytest.mark.parametrize(
    "options",
    [{}, {"network_integrator": "backward-euler", "network_dt": 1e-4}],
    ids=["bdf2-200us", "backward-euler-100us"],
)
def test_implicit_network_integration_matches_the_fine_step_reference(network_run, options):
    """The implicit integrators, at steps 100–200× the reference's, stay within 1e-6 rad of it all along."""
    fast = simulate(TASK, None, "lvi-pdnn", **options)
    assert np.max(np.abs(fast.q[-1] - network_run.q[-1])) < 1e-6
    assert np.max(np.abs(fast.q - network_run.q)) < 1e-6
    assert np.max(np.abs(fast.ddq - network_run.ddq)) < 1e-2
    assert np.max(np.abs(fast.dq - network_run.dq)) < 1e-4
    stats = fast.config["network_integration"]
    dt = options.get("network_dt", 2e-4)
    assert stats["unsettled_steps"] == 0 and stats["linear_solves"] >= 2 * TASK.duration / dt


def test_implicit_integration_refines_where_the_qp_is_infeasible():
    """A pentagram too large for the limits: hundreds of infeasible instants, η runs away.

    There the 200 µs steps are split (measured: 4e-4 rad off without the split, 5e-5 with it).
    """
    task = paper_pentagram(radius=0.22)
    ref = simulate(task, None, "lvi-pdnn", SimulationOptions(duration=1.6), network_integrator="euler", network_dt=2e-6)
    fast = simulate(task, None, "lvi-pdnn", SimulationOptions(duration=1.6))
    assert ref.series["infeasible"].sum() > 300
    assert fast.config["network_integration"]["refined_steps"] > 1000
    assert np.max(np.abs(fast.q - ref.q)) < 1e-4
    assert fast.metrics.max_limit_excess.max() <= 1e-9


def test_implicit_perturbed_network_matches_the_fine_step_reference():
    """(62) couples the arms through ΔD: one 20 × 20 block per step, same agreement over 1 s."""
    ref = simulate(
        TASK, None, "lvi-pdnn-perturbed", SimulationOptions(duration=1.0), network_integrator="euler", network_dt=1e-6,
        seed=7,
    )  # fmt: skip
    fast = simulate(TASK, None, "lvi-pdnn-perturbed", SimulationOptions(duration=1.0), seed=7)
    assert np.max(np.abs(fast.q - ref.q)) < 1e-6
    assert np.max(np.abs(fast.ddq - ref.ddq)) < 1e-2


def test_block_structured_kernels_match_dense_algebra():
    """The compiled field (61) with block-diagonal structure equals the dense matrix formula."""
    from ndso.network.field import FieldWork, NetworkParams, network_field
    from ndso.scheme import SchemeSettings, build_qp
    from ndso.scheme.terms import QPTerms, structure

    rng = np.random.default_rng(5)
    qp = build_qp(TASK, SchemeSettings(), 0.7, TASK.q0 + rng.uniform(-0.1, 0.1, 14), rng.uniform(-1, 1, 14))
    M, q, lo, hi = qp.lvi()
    u = rng.normal(size=20)
    Om_lo = np.concatenate([lo, -1e10 * np.ones(6)])
    Om_hi = np.concatenate([hi, 1e10 * np.ones(6)])
    e = np.clip(u - (M @ u + q), Om_lo, Om_hi) - u
    want = 1e5 * (np.eye(20) + M.T) @ e
    for starts in (TASK.system.starts, None):
        out = [np.empty(14), np.empty(6), np.empty(14), np.empty(6)]
        terms = QPTerms(qp.d, qp.h, lo, hi)
        err = network_field(u[:14].copy(), u[14:].copy(), qp.C, NetworkParams(qp.W, 1e5, 1e10),
                            structure(qp.W, qp.C, starts), terms, FieldWork(*out))  # fmt: skip
        np.testing.assert_allclose(np.concatenate(out[2:]), want, rtol=1e-12, atol=1e-6)
        assert err == pytest.approx(np.abs(e).max(), rel=1e-12)


def test_controller_step_matches_the_exact_solver_along_a_trajectory():
    from ndso.controller import Controller
    from ndso.scheme import SchemeSettings, build_qp
    from ndso.solvers import SolveStatus, get_solver

    ref = simulate(TASK, None, "exact", SimulationOptions(duration=1.0))
    ctl, exact = Controller(TASK), get_solver("exact")
    for i in range(0, len(ref.t), 25):  # path nodes every 0.1 ms: t = i ms is a node, no interpolation
        x = ctl.step(ref.t[i], ref.q[i].copy(), ref.dq[i].copy()).copy()
        qp = build_qp(TASK, SchemeSettings(), ref.t[i], ref.q[i], ref.dq[i])
        np.testing.assert_allclose(x, exact.solve(qp).x, atol=1e-9)
    # every 1 ms in order (η extrapolated from the last two steps), then backwards and repeated
    ctl = Controller(TASK)
    for i in [*range(200, 400), 300, 300, 150, 151, 153]:
        x = ctl.step(ref.t[i], ref.q[i].copy(), ref.dq[i].copy())
        qp = build_qp(TASK, SchemeSettings(), ref.t[i], ref.q[i], ref.dq[i])
        np.testing.assert_allclose(x, exact.solve(qp).x, atol=1e-9)
        assert ctl.last_status == SolveStatus.SOLVED and ctl.fallbacks == 0
    rd, drd, ddrd = (a[0] for a in TASK.sample_paths(np.array([0.5])))
    x = ctl.step_reference(ref.q[500].copy(), ref.dq[500].copy(), rd, drd, ddrd)
    qp = build_qp(TASK, SchemeSettings(), 0.5, ref.q[500], ref.dq[500])
    np.testing.assert_allclose(x, exact.solve(qp).x, atol=1e-9)
    with pytest.raises(ShapeError, match="shape"):
        ctl.step(0.0, np.zeros(7), np.zeros(7))
    for bad_t in (np.nan, np.inf):
        with pytest.raises(ShapeError, match="t must be a finite time"):
            ctl.step(bad_t, ref.q[3].copy(), ref.dq[3].copy())
    q_nan = ref.q[3].copy()
    q_nan[0] = np.nan
    with pytest.raises(ShapeError, match="finite"):
        ctl.step(0.003, q_nan, ref.dq[3].copy())
