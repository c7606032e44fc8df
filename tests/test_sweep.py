"""Sweeps on a local (loopback) Dask cluster: same rows as one by one, resume, failures, bad input."""

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from ndso import ConfigError
from ndso.cli import main
from ndso.sweep import load_sweep, run_one, run_sweep

SMALL = """
sweep: small
base: "4.4"
grid:
  path_scale: [0.5, 1.0]
  rho_v: [100, 200]
  lambda_v: [20, 0]
"""


def write(tmp_path, text, name="sweep.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def stored(folder):
    with sqlite3.connect(folder / "rows.sqlite") as db:
        return db.execute("SELECT run_id, status, invocation FROM runs").fetchall()


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    spec = load_sweep(write(d, SMALL))
    stats = run_sweep(spec, d / "out", workers=2)
    return spec, d / "out", stats


def test_rows_equal_the_same_runs_one_by_one(small_sweep):
    spec, out, stats = small_sweep
    assert stats == {"total": 8, "already_done": 0, "computed": 8, "errors": 4}
    from ndso.sweep import RowStore

    store = RowStore(out, spec.name, spec.hash)
    rows = {r["run_id"]: r for r in store.rows()}
    store.close()
    for rid, params, seed in spec.tasks():
        alone = run_one(spec.base, rid, params, seed)
        row = rows[rid]
        assert row["status"] == alone["status"] and row["params"] == params
        if alone["status"] == "ok":
            for k in ("drift_norm_rad", "max_error_m", "final_error_m", "excess_acceleration", "infeasible_steps"):
                assert row[k] == alone[k], k
            assert row["drift_rad"] == alone["drift_rad"]


def test_a_failing_run_is_recorded_and_the_others_go_on(small_sweep):
    _, out, _ = small_sweep
    rows = stored(out)
    assert sum(s == "error" for _, s, _ in rows) == 4 and sum(s == "ok" for _, s, _ in rows) == 4
    with sqlite3.connect(out / "rows.sqlite") as db:
        errs = [e for (e,) in db.execute("SELECT error FROM runs WHERE status = 'error'")]
    assert all("lambda_v must be a positive" in e for e in errs)


def test_rerun_computes_nothing_and_report_redraws(small_sweep, capsys):
    spec, out, _ = small_sweep
    assert run_sweep(spec, out, workers=1)["computed"] == 0
    assert main(["sweep", "--report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "8 runs, 4 ok, 4 failed" in text and "drift_norm_rad" in text
    for f in ("summary.md", "summary.csv", "distribution.png", "map.png"):
        assert (out / f).stat().st_size > 0


def test_killed_client_resumes_without_recomputing(tmp_path):
    spec_file = write(tmp_path, SMALL.replace("lambda_v: [20, 0]", "rho_p: [0.5, 1, 2]"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ndso", "sweep", str(spec_file), "--out", str(out), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 240
    while time.time() < deadline:
        if (out / "rows.sqlite").exists():
            try:
                if len(stored(out)) >= 3:
                    break
            except sqlite3.OperationalError:
                pass
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the client and its local cluster, mid-sweep
    proc.wait()
    before = stored(out)
    assert 3 <= len(before) < 12
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"{12 - len(before)} runs computed now, {len(before)} were already stored" in again.stdout
    after = stored(out)
    assert len(after) == 12
    first = {rid for rid, _, inv in after if inv == 1}
    assert first == {rid for rid, _, _ in before}  # finished rows were kept, not recomputed


def test_bad_sweeps_are_refused(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"unknown parameter 'rho' in grid; valid: alpha, beta"):
        load_sweep(write(tmp_path, SMALL.replace("rho_v:", "rho:")))
    with pytest.raises(ConfigError, match="grid must map parameters"):
        load_sweep(write(tmp_path, 'sweep: e\nbase: "4.4"\ngrid: {}\n'))
    with pytest.raises(ConfigError, match="non-empty list"):
        load_sweep(write(tmp_path, 'sweep: e\nbase: "4.4"\ngrid: {alpha: []}\n'))
    with pytest.raises(ConfigError, match="varies nothing"):
        load_sweep(write(tmp_path, 'sweep: e\nbase: "4.4"\n'))
    with pytest.raises(ConfigError, match="unknown experiment '9.9'"):
        load_sweep(write(tmp_path, 'sweep: e\nbase: "9.9"\nseeds: {count: 2}\n'))
    spec_file = write(tmp_path, SMALL)
    t0 = time.time()
    code = main(["sweep", str(spec_file), "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:9", "--quiet"])
    assert code == 2 and time.time() - t0 < 30
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in capsys.readouterr().err
    other = load_sweep(write(tmp_path, SMALL.replace("rho_v: [100, 200]", "rho_v: [300]"), "other.yaml"))
    (tmp_path / "mixed").mkdir()
    from ndso.sweep import RowStore

    RowStore(tmp_path / "mixed", other.name, other.hash).close()
    assert main(["sweep", str(spec_file), "--out", str(tmp_path / "mixed"), "--quiet"]) == 2
    assert "holds rows of another sweep" in capsys.readouterr().err
