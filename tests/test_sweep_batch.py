"""Batched sweeps: rows identical to one run at a time, and the compiled infeasible-instant check."""

import math

import numpy as np
import pytest

from ndso import ConfigError
from ndso.config import build_experiment
from ndso.network.feasibility import decide_instants
from ndso.simulation.sampled import flag_infeasible
from ndso.solvers import get_solver
from ndso.solvers.exact import SUSPECT_RESIDUAL
from ndso.sweep import RowStore, load_sweep, run_one, run_sweep
from ndso.sweep.batch import batch_size, batches, run_batch
from ndso.sweep.spec import apply_params

from .test_sweep import SMALL, write

STUDY = "examples/sweeps/robustness_4.5.yaml"


def _rows(folder, spec):
    store = RowStore(folder, spec.name, spec.hash)
    try:
        return {r["run_id"]: r for r in store.rows()}
    finally:
        store.close()


def _same(a: dict, b: dict) -> list[str]:
    """The fields in which two rows differ (the wall time and the invocation number aside; NaN equals NaN)."""
    out = []
    for k in set(a) | set(b):
        if k in ("wall_time_s", "invocation"):
            continue
        x, y = a.get(k), b.get(k)
        if not (x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))):
            out.append(k)
    return out


def test_batched_rows_are_the_rows_of_one_run_per_task(tmp_path):
    """A grid with failing runs, three runs per task on one worker against one run per task on two."""
    spec = load_sweep(write(tmp_path, SMALL))
    seen = []
    one = run_sweep(spec, tmp_path / "one", workers=2, batch=1)
    three = run_sweep(spec, tmp_path / "three", workers=1, batch=3, progress=lambda k, n, row: seen.append(k))
    assert one == three == {"total": 8, "already_done": 0, "computed": 8, "errors": 4, "failed": 6, "stored": 8,
                            "sweep_runs": 8}
    assert sorted(seen) == list(range(1, 9))  # progress once per row, batches or not
    a, b = _rows(tmp_path / "one", spec), _rows(tmp_path / "three", spec)
    assert a.keys() == b.keys() == {rid for rid, _, _ in spec.tasks()}
    assert sum(r["status"] == "error" for r in b.values()) == 4  # a failing run is its own row inside a batch
    for rid in a:
        assert not _same(a[rid], b[rid]), (rid, _same(a[rid], b[rid]))


def test_a_batch_is_its_runs_one_by_one():
    spec = load_sweep(STUDY)
    runs = spec.tasks()[3:6]
    together = run_batch(spec.base, runs)
    assert [r["run_id"] for r in together] == [rid for rid, _, _ in runs]
    for row, (rid, params, seed) in zip(together, runs, strict=True):
        assert not _same(row, run_one(spec.base, rid, params, seed))


@pytest.mark.parametrize("seed", [4, 5])  # seed 4 has infeasible instants, seed 5 none
def test_compiled_instant_check_gives_the_python_checks_flags(seed):
    spec = load_sweep(STUDY)
    exp = build_experiment(apply_params(spec.base, {}, seed))
    slv = get_solver(exp.solver, **exp.solver_options)
    series = slv.integrate(exp.task, exp.settings, exp.task.duration, exp.options.record_dt)
    python = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in series.items()}
    suspect = (series["residual"] > SUSPECT_RESIDUAL) & ~series["infeasible"] & ~series["_certified"]
    assert suspect.sum() > 50  # the perturbed network leaves a residual: there is something to decide
    flag_infeasible(exp.task, exp.settings, python)
    decided = decide_instants(exp.task, exp.settings, series)
    assert decided == suspect.sum()
    assert not np.any((series["residual"] > SUSPECT_RESIDUAL) & ~series["infeasible"] & ~series["_certified"])
    flag_infeasible(exp.task, exp.settings, series)  # nothing left for it
    assert np.array_equal(series["infeasible"], python["infeasible"])
    assert (python["infeasible"].sum() > 0) == (seed == 4)


def test_the_row_with_the_compiled_check_is_the_row_with_the_python_check(monkeypatch):
    import ndso.network.feasibility as feasibility

    spec = load_sweep(STUDY)
    fast = run_one(spec.base, "x", {}, 4)
    monkeypatch.setattr(feasibility, "decide_instants", lambda task, settings, series: 0)  # all left to Python
    assert not _same(fast, run_one(spec.base, "x", {}, 4))
    assert fast["infeasible_steps"] > 0


def test_batch_option_is_checked_and_not_part_of_the_sweep(tmp_path):
    plain = load_sweep(write(tmp_path, SMALL))
    five = load_sweep(write(tmp_path, SMALL + "batch: 5\n", "b.yaml"))
    assert five.batch == 5 and plain.batch is None and five.hash == plain.hash  # same rows folder either way
    with pytest.raises(ConfigError, match="batch must be a positive integer"):
        load_sweep(write(tmp_path, SMALL + "batch: 0\n", "c.yaml"))
    with pytest.raises(ConfigError, match="batch must be a positive integer"):
        run_sweep(plain, tmp_path / "out", batch=0)
    assert batch_size(1000, 2) == 16 and batch_size(16, 2) == 2 and batch_size(3, 2) == 1 and batch_size(9, 2, 4) == 4
    assert batches(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]


def test_a_batch_of_seeds_builds_its_experiment_once(monkeypatch):
    """The seeds of a study share one built experiment in a batch; each run still has its own seed and rows."""
    import ndso.config as config

    spec = load_sweep(STUDY)
    real, seeds = config.build_experiment, []
    monkeypatch.setattr(config, "build_experiment", lambda doc: seeds.append(doc["seed"]) or real(doc))
    rows = run_batch(spec.base, spec.tasks()[7:10])
    assert seeds == [7]  # built for the first run only
    assert [r["seed"] for r in rows] == [7, 8, 9]
    assert len({r["drift_norm_rad"] for r in rows}) == 3  # three perturbations, not one
    seeds.clear()
    for row, (rid, params, seed) in zip(rows, spec.tasks()[7:10], strict=True):
        assert not _same(row, run_one(spec.base, rid, params, seed))  # built alone: the same row
    assert seeds == [7, 8, 9]


def test_path_table_is_sampled_once_per_task_and_left_as_sampled():
    from ndso.network.integrate import NetworkIntegration, path_table

    spec = load_sweep(STUDY)
    exp = build_experiment(apply_params(spec.base, {}, 1))
    node_dt = NetworkIntegration().path_node_dt  # the study's (its file sets no path_node_dt)
    n_nodes = int(np.ceil(exp.task.duration / node_dt)) + 2  # integrate_network's nodes over [0, T]
    table = path_table(exp.task, node_dt, n_nodes)
    assert path_table(exp.task, node_dt, n_nodes) is table
    assert path_table(exp.task, node_dt, 11).R.shape == (11, exp.task.system.n_task)
    table = path_table(exp.task, node_dt, n_nodes)
    exp.run()  # the run reads the table kept for its task
    assert path_table(exp.task, node_dt, n_nodes) is table
    nodes = np.arange(n_nodes) * node_dt
    for kept, fresh in zip(table[1:4], exp.task.sample_paths(nodes), strict=True):
        np.testing.assert_array_equal(kept, fresh)
