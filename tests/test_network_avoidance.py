"""Avoidance rows inside the coupled network integration: the slots, the blocks, the step's fixed point, whole runs."""

import json
import os

import numpy as np
import pytest

from ndso.cli import main
from ndso.collision import AvoidanceSettings, Collision, CollisionModel, Sphere, avoidance_rows, measure, with_rows
from ndso.config import load_experiment
from ndso.exceptions import ShapeError
from ndso.network.field import NetworkParams, field_work, network_field
from ndso.network.implicit import LVIData, implicit_network_step, lvi_data, step_scratch
from ndso.network.integrate import NetworkIntegration, integrate_network, network_blocks
from ndso.network.perturbation import Perturbation
from ndso.network.rows import ETA_BOUND, INACTIVE_B, fill_rows, network_rows, row_blocks, rows_into_lvi
from ndso.result import SimulationResult
from ndso.scheme import VARPI, build_qp
from ndso.scheme.terms import QPTerms, structure
from ndso.simulation import SimulationOptions, simulate
from ndso.solvers import get_solver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CROSSING_AVOID = os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml")
CROSSING_NETWORK = os.path.join(ROOT, "examples", "crossing_arms_avoid_network.yaml")
#: the explicit run's horizon [s]: through the closest approach (t ≈ 2 s) and the rows' hold
EXPLICIT_T = 2.5
GAMMA = 1e5
TOL = 1e-6


@pytest.fixture(scope="module")
def crossing():
    return load_experiment(CROSSING_AVOID)


@pytest.fixture(scope="module")
def exact_run(crossing):
    """The sampled exact run of the crossing arms: states where the rows are close and active."""
    return simulate(crossing.task, crossing.settings, "exact", crossing.options, collision=crossing.collision)


def _near_state(exp, res, rng):
    """A recorded state of ``res`` with some pair inside the influence distance."""
    d = res.collision.distance
    near = np.flatnonzero(d < exp.collision.settings.influence)
    i = int(rng.choice(near))
    return i, res.series["q"][i].copy(), res.series["dq"][i].copy()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_slots_hold_each_pairs_row_and_far_pairs_are_inactive(crossing, exact_run, seed):
    """Slot k is pair k's barrier row (as avoidance_rows gives it) when the pair is close, else (0, INACTIVE_B)."""
    rng = np.random.default_rng(seed)
    _, q, dq = _near_state(crossing, exact_run, rng)
    rows = network_rows(crossing.collision)
    p = fill_rows(crossing.task.system.chains, rows, q, dq)
    ref = avoidance_rows(crossing.task.system, crossing.collision.model, q, dq, crossing.collision.settings)
    assert p == ref.n_rows > 0 and rows.active[0] == p
    close = set(ref.pairs.tolist())
    for k in range(len(crossing.collision.model.pairs)):
        if k in close:
            r = int(np.flatnonzero(ref.pairs == k)[0])
            np.testing.assert_allclose(rows.ineq.A[k], rows.scale * ref.A[r], rtol=0, atol=1e-12)
            assert rows.ineq.b[k] == pytest.approx(rows.scale * ref.b[r], rel=1e-12)
        else:
            assert not np.any(rows.ineq.A[k]) and rows.ineq.b[k] == INACTIVE_B


def test_arm_arm_rows_merge_the_arms_blocks_and_obstacle_rows_do_not(crossing):
    sys = crossing.task.system
    n, m = sys.n_joints, sys.n_task
    W = np.eye(n)
    base = network_blocks(sys.rows.gstarts, W, False, sys.rows.gtstarts)
    assert len(base[1]) - 1 == 2  # the paper's network: one block per arm
    p = len(crossing.collision.model.pairs)
    bidx, bstart, _, _ = row_blocks(base, n, m, crossing.collision)
    assert len(bstart) - 1 == 1 and sorted(bidx.tolist()) == list(range(n + m + p))
    # two arms, each near its own ball, no arm–arm pairs: the arms stay apart, each with its slot
    balls = [Sphere([0.5, -0.3, 0.8], 0.05, "ballL"), Sphere([0.5, 0.3, 0.8], 0.05, "ballR")]
    pairs = [("L.link7", "ballL"), ("R.link7", "ballR")]
    own = Collision(CollisionModel(sys, balls, pairs=pairs), AvoidanceSettings())
    bidx, bstart, _, _ = row_blocks(base, n, m, own)
    blocks = [set(bidx[bstart[b] : bstart[b + 1]].tolist()) for b in range(len(bstart) - 1)]
    assert blocks == [set(range(7)) | {14, 15, 16, 20}, set(range(7, 14)) | {17, 18, 19, 21}]


def _lvi_with_rows(exp, q, dq, t):
    """The network's LVI of u = [x; η; μ] at (q, dq, t), assembled by the integrator's kernels, and the QP."""
    sys = exp.task.system
    qp = build_qp(exp.task, exp.settings, t, q, dq)
    rows = network_rows(exp.collision)
    fill_rows(sys.chains, rows, q, dq)
    n, m, p = qp.n_vars, qp.n_eq, rows.ineq.b.shape[0]
    L = n + m + p
    lvi = LVIData(np.zeros((L, L)), np.empty(L), np.empty(L), np.empty(L))
    sp = structure(qp.W, qp.C, sys.starts)
    lvi_data(qp.W, qp.C, QPTerms(qp.d, qp.h, qp.lower, qp.upper), VARPI, sp, lvi)
    rows_into_lvi(rows, n, m, VARPI, lvi)
    ref = avoidance_rows(sys, exp.collision.model, q, dq, exp.collision.settings)
    return lvi, with_rows(qp, ref), rows


def test_fixed_point_of_the_step_with_active_rows_is_the_exact_answer(crossing, exact_run):
    """At feasible instants of the crossing with active rows, the implicit step's fixed point is the exact θ̈."""
    ex = get_solver("exact")
    checked = 0
    for i in range(0, len(exact_run.t), 25):
        q, dq = exact_run.series["q"][i], exact_run.series["dq"][i]
        lvi, qp, rows = _lvi_with_rows(crossing, q, dq, exact_run.t[i])
        if qp.n_ineq == 0:
            continue
        sol = ex.solve(qp)
        if sol.infeasible or not np.any(sol.mu > 1e-6):
            continue
        L = lvi.M.shape[0]
        u, act = np.zeros(L), np.zeros(L, np.int64)
        idx = np.arange(L, dtype=np.int64)
        zD, zS = np.zeros((L, L)), np.zeros(L)
        scratch = step_scratch(L)
        for _ in range(1000):  # backward Euler, 10 ms steps: contracts every mode, the active set settles
            err, _ = implicit_network_step(u, u.copy(), lvi, zD, zS, 1e-2, GAMMA, idx, L, act, scratch, 8)
            if err < 1e-12:
                break
        assert err < 1e-10
        np.testing.assert_allclose(u[: qp.n_vars], sol.x, rtol=0, atol=TOL)
        # the explicit field (the fine-step reference's) on the same slots is at rest there too
        n, m = qp.n_vars, qp.n_eq
        ineq = rows.ineq._replace(mu=u[n + m :].copy())
        net = NetworkParams(qp.W, GAMMA, ETA_BOUND)
        sp = structure(qp.W, qp.C, crossing.task.system.starts)
        work = field_work(n, m)
        e = network_field(u[:n].copy(), u[n : n + m].copy(), qp.C, net, sp, QPTerms(qp.d, qp.h, qp.lower, qp.upper),
                          work, ineq)  # fmt: skip
        assert e < 1e-9 and np.abs(work.dx).max() < 1e-9 * GAMMA and np.abs(ineq.dmu).max() < 1e-9 * GAMMA
        assert np.any(ineq.mu > 1e-6)  # some row is active in the network too
        checked += 1
    assert checked >= 3  # the walk met instants with active rows


def _distances(exp, q_rows):
    """The smallest distance over all pairs at each recorded state, measured again from θ."""
    return np.array([float(measure(exp.collision.model, q, np.zeros_like(q)).d.min()) for q in q_rows])


def test_default_network_run_keeps_the_crossing_arms_apart(tmp_path, capsys):
    """`ndso run` of the crossing arms with the default solver (the network, BDF2): the margin holds all along."""
    exp = load_experiment(CROSSING_NETWORK)
    assert exp.solver == "lvi-pdnn" and exp.collision.avoid
    out = tmp_path / "out"
    code = main(["run", CROSSING_NETWORK, "--out", str(out), "--quiet"])
    capsys.readouterr()
    entry = json.loads((out / "summary.json").read_text())[exp.id]
    res = SimulationResult.load(out / exp.id / "result.npz")
    margin = exp.collision.settings.margin
    c = entry["collision"]
    assert c["margin_m"] == margin == c["floor_m"] and c["min_distance_m"] >= margin - TOL
    d = _distances(exp, res.q)
    assert d.min() >= margin - TOL and d.min() < margin + 1e-3  # the rows held the arms at the margin
    assert res.config["solver"]["name"] == "lvi-pdnn" and res.config["network_rows"]["slots"] == 11
    assert res.config["network_rows"]["max_active"] > 0
    # the hands cannot pass 3 cm apart at the margin: the task is given up there, reported, never success
    oc = entry["outcome"]
    assert not oc["ok"] and code == 3 and oc["infeasible_steps"] > 0 and "collision" not in oc["flags"]


def test_explicit_network_run_keeps_the_crossing_arms_apart(crossing):
    """Explicit Euler at 1 µs (the fine reference) through the closest approach of the crossing arms.

    Kinematics and rows every 10 µs (kin_every = 10) keep the 2.5 million steps affordable.
    """
    opts = SimulationOptions(duration=EXPLICIT_T, record_dt=1e-3)
    res = simulate(crossing.task, crossing.settings, "lvi-pdnn", opts, collision=crossing.collision,
                   network_integrator="euler", network_dt=1e-6, kin_every=10)  # fmt: skip
    margin = crossing.collision.settings.margin
    d = _distances(crossing, res.q)
    assert d.min() >= margin - TOL and d.min() < margin + 1e-3
    assert res.config["collision"]["min_distance_m"] == pytest.approx(d.min(), abs=1e-12)


def test_perturbed_network_takes_the_rows_with_its_perturbation_over_the_multipliers_too(crossing):
    """(62) with rows: ΔD, ΔS drawn for N + M + P entries; a wrongly sized perturbation is refused."""
    opts = SimulationOptions(duration=0.05)
    res = simulate(crossing.task, crossing.settings, "lvi-pdnn-perturbed", opts, collision=crossing.collision)
    assert np.all(np.isfinite(res.q)) and res.config["network_rows"]["slots"] == 11
    sys = crossing.task.system
    with pytest.raises(ShapeError, match="N \\+ M \\+ P = 14 \\+ 6 \\+ 11"):
        integrate_network(crossing.task, crossing.settings, GAMMA, Perturbation(sys.n_joints + sys.n_task, 0),
                          NetworkIntegration(), 0.01, 1e-3, collision=crossing.collision)  # fmt: skip


def test_measuring_only_leaves_the_network_run_as_it_was(crossing):
    """avoid=False: the network's QP is the paper's, the run is bit for bit the run without collision checking."""
    opts = SimulationOptions(duration=0.2)
    plain = simulate(crossing.task, crossing.settings, "lvi-pdnn", opts)
    only = Collision(crossing.collision.model, crossing.collision.settings, avoid=False)
    measured = simulate(crossing.task, crossing.settings, "lvi-pdnn", opts, collision=only)
    assert np.array_equal(plain.q, measured.q) and np.array_equal(plain.ddq, measured.ddq)
    assert "network_rows" not in measured.config



def test_fill_rows_compiles_under_a_kernel_without_reference_counting(cold_cache_run):
    """The implicit steps are compiled without reference counting (``_nrt=False``), which a callee that does not
    state the flag inherits; the rows' link points allocate, so ``fill_rows`` states ``_nrt=True``. A kernel cached
    or compiled earlier with reference counting hides a callee that cannot compile so: a fresh process with an empty
    cache calls ``fill_rows`` from such a kernel before anything else compiles it."""
    script = (
        "import numpy as np\n"
        "from numba import njit\n"
        "from ndso.collision import AvoidanceSettings, Collision, CollisionModel\n"
        "from ndso.network.rows import fill_rows, network_rows\n"
        "from ndso.tasks import paper_pentagram\n"
        "task = paper_pentagram()\n"
        "model = CollisionModel(task.system)\n"
        "rows = network_rows(Collision(model, AvoidanceSettings(margin=0.05, influence=3.0)))\n"
        "@njit(_nrt=False)\n"
        "def steps(chains, rows, q, dq):\n"
        "    return fill_rows(chains, rows, q, dq)\n"
        "print(steps(task.system.chains, rows, task.q0.copy(), np.zeros(task.system.n_joints)))\n"
    )
    assert int(cold_cache_run(script).split()[-1]) >= 0
