"""A real Dask cluster on loopback: a scheduler and two workers as processes, one worker killed
mid-sweep; the sweep finishes, resumes, and its rows equal a local run's bit for bit."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DASK = shutil.which("dask")
pytestmark = pytest.mark.skipif(DASK is None, reason="the `dask` command line (dask[distributed]) is not installed")

SWEEP = """sweep: cluster-47
base: "4.2"
grid: {solver: [lvi-pdnn-perturbed], alpha: [4.0, 6.0]}
seeds: {start: 0, count: 5}
"""
COMPARED = (
    "status", "outcome", "drift_rad", "drift_norm_rad", "max_abs_drift_rad", "max_error_m", "final_error_m",
    "excess_angle", "excess_velocity", "excess_acceleration", "infeasible_steps", "limits_active_steps",
)  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rows(folder) -> list[tuple]:
    if not os.path.exists(os.path.join(folder, "rows.sqlite")):
        return []
    db = sqlite3.connect(os.path.join(folder, "rows.sqlite"), timeout=30)
    try:
        return db.execute("SELECT run_id, invocation FROM runs").fetchall()
    except sqlite3.OperationalError:  # the sweep is still creating its tables
        return []
    finally:
        db.close()


def _wait_for(predicate, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.05)


def test_sweep_on_a_real_cluster_survives_a_killed_worker_and_resumes(tmp_path):
    from ndso.sweep import load_sweep, run_one
    from ndso.sweep.store import RowStore

    env = {**os.environ, "PYTHONPATH": os.path.join(ROOT, "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []  # the cluster: scheduler and workers, each in its own session
    clients: list[subprocess.Popen] = []
    log = open(tmp_path / "cluster.log", "w")

    def start(*args: str) -> subprocess.Popen:
        p = subprocess.Popen([DASK, *args], env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path,
                             start_new_session=True)  # fmt: skip
        procs.append(p)
        return p

    spec_file = tmp_path / "sweep.yaml"
    spec_file.write_text(SWEEP)
    out = tmp_path / "rows"
    cmd = [sys.executable, "-m", "ndso", "sweep", str(spec_file), "--scheduler", address, "--out", str(out), "--quiet"]
    try:
        start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        workers = [start("worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard", "--name", f"w{i}",
                         "--host", "127.0.0.1") for i in (1, 2)]  # fmt: skip
        from dask.distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=30)
        # the first 6 runs; one worker is killed as soon as the first row is stored
        sweep = subprocess.Popen([*cmd, "--count", "6"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True, cwd=tmp_path)  # fmt: skip
        clients.append(sweep)
        _wait_for(lambda: len(_rows(out)) >= 1, 60, "the first stored row")
        stored_at_kill = len(_rows(out))
        os.killpg(workers[0].pid, signal.SIGKILL)
        stdout, stderr = sweep.communicate(timeout=60)
        assert sweep.returncode == 0, stderr
        assert stored_at_kill < 6  # the kill came mid-sweep
        first = _rows(out)
        assert len(first) == 6 and {inv for _, inv in first} == {1}
        # resume: the same command computes only the 4 missing runs
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        assert "4 runs computed now, 6 were already stored" in done.stdout
        rows = _rows(out)
        assert len(rows) == 10 and len({r for r, _ in rows}) == 10
        assert sorted(inv for _, inv in rows) == [1] * 6 + [2] * 4  # none lost, none computed twice
    finally:
        for p in clients:
            if p.poll() is None:
                p.kill()
        for p in reversed(procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in clients + procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()
    # bit for bit against the same runs computed here, in this process
    spec = load_sweep(spec_file)
    store = RowStore(out, "", "", create=False)
    try:
        stored = {r["run_id"]: r for r in store.rows()}
    finally:
        store.close()
    assert set(stored) == {rid for rid, _, _ in spec.tasks()}
    for rid, params, seed in spec.tasks():
        local = run_one(spec.base, rid, params, seed)
        for key in COMPARED:
            assert json.dumps(stored[rid][key]) == json.dumps(local[key]), (rid, key)
