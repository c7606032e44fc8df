"""Sweeps on a local (loopback) Dask cluster: same rows as one by one, resume, failures, bad input."""

import os
import re
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from ndso import ConfigError
from ndso.cli import main
from ndso.sweep import apply_params, load_sweep, run_one, run_sweep

SMALL = """
sweep: small
base: "4.4"
grid:
  path_scale: [0.5, 1.0]
  rho_v: [100, 200]
  duration: [4, 1.0e+9]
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
    assert stats == {"total": 8, "already_done": 0, "computed": 8, "errors": 4, "failed": 6, "stored": 8,
                     "sweep_runs": 8}
    from ndso.sweep import RowStore

    store = RowStore(out, spec.name, spec.hash)
    rows = {r["run_id"]: r for r in store.rows()}
    store.close()
    for rid, params, seed in spec.tasks():
        alone = run_one(spec.base, rid, params, seed)
        row = rows[rid]
        assert row["status"] == alone["status"] and row["params"] == params
        if alone["status"] == "ok":
            for k in ("drift_norm_rad", "max_error_m", "final_error_m", "excess_acceleration", "infeasible_steps",
                      "outcome"):  # fmt: skip
                assert row[k] == alone[k], k
            assert row["drift_rad"] == alone["drift_rad"]


def test_a_failing_run_is_recorded_and_the_others_go_on(small_sweep):
    _, out, _ = small_sweep
    rows = stored(out)
    assert sum(s == "error" for _, s, _ in rows) == 4 and sum(s == "ok" for _, s, _ in rows) == 4
    with sqlite3.connect(out / "rows.sqlite") as db:
        errs = [e for (e,) in db.execute("SELECT error FROM runs WHERE status = 'error'")]
    assert all("samples (1e+09 s every 0.001 s), above the ceiling" in e for e in errs)


def test_rerun_computes_nothing_and_report_redraws(small_sweep, capsys):
    spec, out, _ = small_sweep
    assert run_sweep(spec, out, workers=1)["computed"] == 0
    assert main(["sweep", "--report", str(out)]) == 0
    text = capsys.readouterr().out
    # the 1e9 s runs raise (beyond the run budget, found when built); the pseudo-inverse breaks the
    # acceleration limit on the full-size star only
    assert "8 runs: 4 error, 2 limit-broken, 2 tracked" in text and "drift_norm_rad" in text
    assert "Failure rate (runs not in tracked / tracked-limits-active): 6/8 = 75.00 %" in text
    assert "| error | 4 | 50.00 % |" in text and "| limit-broken | 2 | 25.00 % |" in text
    assert "## Runs that raised (4)" in text and "above the ceiling" in text
    csv_text = (out / "summary.csv").read_text()
    assert "outcome,limit-broken,8,2" in csv_text and "outcome,error,8,4" in csv_text
    for f in ("summary.md", "summary.csv", "distribution.png", "map.png"):
        assert (out / f).stat().st_size > 0


def test_killed_client_resumes_without_recomputing(tmp_path):
    spec_file = write(tmp_path, SMALL.replace("duration: [4, 1.0e+9]", "rho_p: [0.5, 1, 2]"))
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
    code = main(["sweep", str(spec_file), "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:9", "--quiet"])
    assert code == 2
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # nothing written: it left x/rows.sqlite (a meta table, no run)
    other = load_sweep(write(tmp_path, SMALL.replace("rho_v: [100, 200]", "rho_v: [300]"), "other.yaml"))
    (tmp_path / "mixed").mkdir()
    from ndso.sweep import RowStore

    RowStore(tmp_path / "mixed", other.name, other.hash).close()
    assert main(["sweep", str(spec_file), "--out", str(tmp_path / "mixed"), "--quiet"]) == 2
    assert "holds rows of another sweep" in capsys.readouterr().err


def _closed_port() -> int:
    """A local TCP port nothing listens on (bound, then let go)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_writes_nothing_and_keeps_what_was_there(tmp_path):
    from ndso.sweep import RowStore

    spec = load_sweep(write(tmp_path, 'sweep: tiny\nbase: "4.2"\ngrid: {path_scale: [1.0, 3.0], alpha: [2, 4]}\n'))
    address = f"tcp://127.0.0.1:{_closed_port()}"

    def refused(out):
        with pytest.raises(ConfigError, match=f"^cannot reach the Dask scheduler at '{address}' within 0.5 s"):
            run_sweep(spec, out, scheduler=address, timeout_s=0.5)

    refused(tmp_path / "new" / "sch")  # the folders it made go too
    assert not (tmp_path / "new").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    refused(empty)  # a folder that was there stays, without a store
    assert empty.is_dir() and os.listdir(empty) == []
    kept = tmp_path / "kept"
    store = RowStore(kept, spec.name, spec.hash)  # a store that was there, with one run of four
    rid, params, seed = spec.tasks()[0]
    store.add({"run_id": rid, "params": params, "seed": seed, "status": "error", "error": "x", "wall_time_s": 0.0,
               "outcome": "error", "flags": ["error"]}, 1)  # fmt: skip
    store.close()
    refused(kept)
    assert stored(kept) == [(rid, "error", 1)]
    bare = tmp_path / "bare"
    RowStore(bare, spec.name, spec.hash).close()  # a store that was there without a run is not this call's
    refused(bare)
    assert (bare / "rows.sqlite").is_file() and stored(bare) == []


def test_ctrl_c_before_the_first_row_leaves_no_folder(tmp_path, monkeypatch):
    import ndso.sweep.runner as runner
    from ndso.sweep import SweepInterrupted

    def interrupted(*a, **k):  # Ctrl-C while the local cluster starts
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "_client", interrupted)
    spec = load_sweep(write(tmp_path, 'sweep: tiny\nbase: "4.2"\ngrid: {alpha: [2, 4]}\n'))
    with pytest.raises(SweepInterrupted, match="stopped: 0 of 2 stored"):
        run_sweep(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_ctrl_c_while_the_local_cluster_starts_stops_the_sweep(tmp_path, capsys, monkeypatch):
    # SIGINT was ignored for the whole start: a Ctrl-C then was lost and the sweep ran to its end (exit 0)
    import dask.distributed

    from ndso.sweep import RowStore

    real = dask.distributed.LocalCluster
    started = []

    def ctrl_c_during_the_start(*a, **k):
        started.append(real(*a, **k))
        os.kill(os.getpid(), signal.SIGINT)  # the terminal's Ctrl-C, before the start returns
        return started[-1]

    monkeypatch.setattr(dask.distributed, "LocalCluster", ctrl_c_during_the_start)
    spec_file = write(tmp_path, 'sweep: tiny\nbase: "4.2"\ngrid: {alpha: [2, 4, 6]}\n')
    spec = load_sweep(spec_file)
    out = tmp_path / "out"
    store = RowStore(out, spec.name, spec.hash)  # one run stored by an earlier invocation
    rid, params, seed = spec.tasks()[0]
    store.add({"run_id": rid, "params": params, "seed": seed, "status": "error", "error": "x", "wall_time_s": 0.0,
               "outcome": "error", "flags": ["error"]}, 1)  # fmt: skip
    store.close()
    assert main(["sweep", str(spec_file), "--out", str(out), "--workers", "1", "--quiet"]) == 130
    err = capsys.readouterr().err
    assert [ln for ln in err.splitlines() if ln.strip()] == ["ndso: stopped: 1 of 3 stored; the same command resumes"]
    assert stored(out) == [(rid, "error", 1)]  # kept, and no run computed after the Ctrl-C
    assert len(started) == 1 and started[0].status.name == "closed"


def test_the_local_cluster_workers_ignore_ctrl_c_and_this_process_takes_it_again():
    from ndso.sweep.runner import _client, _quiet_close

    client, cluster = _client(None, 2, 5.0)
    try:  # the workers ignore SIGINT themselves (they no longer inherit an ignored SIGINT)
        ignored = client.run(lambda: __import__("signal").getsignal(2) == __import__("signal").SIG_IGN)
    finally:
        _quiet_close(client, cluster)
    assert list(ignored.values()) == [True, True]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


BAD_GRID = """sweep: bad
base: "4.2"
grid: {alpha: [1, -2]}
"""


def test_an_invalid_grid_value_is_refused_at_its_line(tmp_path):
    f = write(tmp_path, BAD_GRID)
    with pytest.raises(ConfigError) as info:
        load_sweep(f)
    assert str(info.value) == f"{f}:3: grid.alpha value -2 is invalid: scheme.alpha must be positive, got -2.0"
    # a value on its own line is named by that line; the values a parameter scales or sets are
    # checked where the run puts them (path_scale: the paths' sizes; duration: the paths' durations)
    cases = [
        ("grid:\n  rho_v: [100]\n  path_scale:\n    - 1\n    - -0.5\n", 7,
         "grid.path_scale value -0.5 is invalid: path_scale must be a finite number > 0"),
        ("grid:\n  duration: [2, 0]\n", 4, "grid.duration value 0 is invalid: paths.L.duration must be positive"),
        ("grid:\n  gamma: [1.0e+5, .inf]\n", 4, "grid.gamma value inf is invalid: solver.gamma must be finite"),
        ("grid:\n  solver: [lvi-pdnn, pinvv]\n", 4, "grid.solver value 'pinvv' is invalid: unknown solver 'pinvv'"),
        ("random:\n  count: 3\n  params:\n    lambda_v: [-1, 5]\n", 6,
         "random.params.lambda_v bound -1 is invalid: scheme.lambda_v must be positive, got -1.0"),
        ("random:\n  count: 3\n  params:\n    lambda_v: [a, b]\n", 6, "random.params.lambda_v must be [low, high]"),
        ("random:\n  count: 3\n  seed: abc\n  params:\n    alpha: [1, 2]\n", 5,
         "random.seed must be an integer >= 0, got 'abc'"),
        ("random:\n  count: 3\n  seed: 1.5\n  params:\n    alpha: [1, 2]\n", 5, "random.seed must be an integer"),
        ("random:\n  count: 3\n  sed: 1\n  params:\n    alpha: [1, 2]\n", 3, "unknown key 'sed' in random"),
    ]  # fmt: skip
    for body, line, message in cases:
        f = write(tmp_path, f'sweep: bad\nbase: "4.2"\n{body}')
        with pytest.raises(ConfigError) as info:
            load_sweep(f)
        assert str(info.value).startswith(f"{f}:{line}: {message}"), (body, str(info.value))


SCALE = "path_scale must be a finite number > 0 (a factor on the base paths' sizes), got"


def test_path_scale_must_be_positive_for_every_kind_of_path(tmp_path):
    # waypoints were multiplied unchecked: path_scale 0 ran a path of zero size (tracked, error 0),
    # -1 a mirrored one; a shape's 0 was refused only as "paths.L.height must be positive"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    (tmp_path / "my-square.yaml").write_text(open(os.path.join(root, "examples", "my_square.yaml")).read())
    cases = [
        ("my-square.yaml", "grid:\n  path_scale:\n    - 0\n    - 1\n", 5,
         f"grid.path_scale value 0 is invalid: {SCALE} 0.0"),
        ("my-square.yaml", "grid: {path_scale: [1, -1]}\n", 3, f"grid.path_scale value -1 is invalid: {SCALE} -1.0"),
        ("my-square.yaml", "grid: {path_scale: [1, .nan]}\n", 3, f"grid.path_scale value nan is invalid: {SCALE} nan"),
        ("my-square.yaml", "random:\n  count: 2\n  params:\n    path_scale: [0, 2]\n", 6,
         f"random.params.path_scale bound 0 is invalid: {SCALE} 0.0"),
        ("4.2", "grid: {path_scale: [1, 0]}\n", 3, f"grid.path_scale value 0 is invalid: {SCALE} 0.0"),
        ("4.2", "grid: {path_scale: [1, .inf]}\n", 3, f"grid.path_scale value inf is invalid: {SCALE} inf"),
    ]  # fmt: skip
    for base, body, line, message in cases:
        f = write(tmp_path, f'sweep: scale\nbase: "{base}"\n{body}')
        with pytest.raises(ConfigError) as info:
            load_sweep(f)
        assert str(info.value) == f"{f}:{line}: {message}", (base, body)
    for value in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="^" + re.escape(SCALE)):
            apply_params(load_sweep(write(tmp_path, 'sweep: s\nbase: "my-square.yaml"\ngrid: {alpha: [4]}\n')).base,
                         {"path_scale": value}, None)  # fmt: skip
    spec = load_sweep(write(tmp_path, 'sweep: ok\nbase: "my-square.yaml"\ngrid: {path_scale: [0.5, 1]}\n'))
    half = apply_params(spec.base, spec.runs[0][0], None)
    assert half["paths"]["L"]["waypoints"][1] == [0.02, 0.0, 0.0]


def test_cli_refuses_an_invalid_grid_value_before_any_cluster(tmp_path, capsys, monkeypatch):
    import ndso.sweep as sweep_pkg

    def no_sweep(*a, **k):
        raise AssertionError("the sweep ran")

    monkeypatch.setattr(sweep_pkg, "run_sweep", no_sweep)
    f = write(tmp_path, BAD_GRID)
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 2
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [f"ndso: error: {f}:3: grid.alpha value -2 is invalid: scheme.alpha must be "
                                         "positive, got -2.0"]  # fmt: skip
    assert captured.out == "" and not out.exists()


def test_a_valid_grid_loads_and_each_distinct_value_is_checked_once(tmp_path, monkeypatch):
    import ndso.sweep.spec as spec_mod

    checked = []
    real = spec_mod.validate_sections

    def counting(doc, *a, **k):
        checked.append(doc)
        return real(doc, *a, **k)

    monkeypatch.setattr(spec_mod, "validate_sections", counting)
    text = 'sweep: ok\nbase: "4.2"\ngrid:\n  alpha: [1, 2, 1, 2]\n  path_scale: [0.5, 1]\nrandom:\n  count: 3\n' \
           "  params: {rho_v: [0, 150]}\n"  # fmt: skip
    spec = load_sweep(write(tmp_path, text))
    assert len(spec.runs) == 4 * 2 * 3
    assert len(checked) == 2 + 2 + 2  # alpha 1, 2; path_scale 0.5, 1; the two bounds of rho_v
    assert {p["alpha"] for p, _ in spec.runs} == {1.0, 2.0}
    assert all(0 <= p["rho_v"] < 150 for p, _ in spec.runs)


REPLAY = """
sweep: replay
base: "4.5"
seeds: {start: 3, count: 2}
grid:
  rho_v: [200, 150]
"""


def test_count_shrinks_and_the_replay_command_of_a_worst_run_reproduces_it(tmp_path, capsys):
    import json
    import shlex

    spec_file = write(tmp_path, REPLAY)
    out = tmp_path / "out"
    assert main(["sweep", str(spec_file), "--out", str(out), "--workers", "2", "--count", "3", "--quiet"]) == 0
    text = capsys.readouterr().out
    # a partial sweep says so: in summary.md (printed) and in the last line
    assert "3 of 4 runs: " in text and "; 1 not run (--count, or the sweep stopped early)" in text
    assert "Failure rate over the 3 runs done " in text
    assert text.splitlines()[-1].startswith("3 runs computed now, 0 were already stored, ")
    assert text.splitlines()[-1].endswith("; 3 of the sweep's 4 runs are stored, 1 not run (--count 3): the same "
                                          f"command without --count runs them; rows in {out / 'rows.sqlite'}")
    assert len(stored(out)) == 3
    md = (out / "summary.md").read_text()
    assert md.splitlines()[2].startswith("3 of 4 runs: ")
    block = md.split("## Worst runs by max position error [m]")[1]
    line = [ln for ln in block.splitlines() if ln.startswith("| ") and "`ndso run" in ln][0]
    cmd = line.split("`")[1]
    argv = shlex.split(cmd)
    assert argv[:3] == ["ndso", "run", "4.5"] and "--seed" in argv and "--set" in argv
    from ndso.sweep import RowStore

    store = RowStore(out, "", "", create=False)
    rows = store.rows()
    store.close()
    seed = int(argv[argv.index("--seed") + 1])
    rho_v = float(argv[argv.index("--set") + 1].split("=")[1])
    row = next(r for r in rows if r["seed"] == seed and r["params"] == {"rho_v": rho_v})
    assert row["max_error_m"] == max(r["max_error_m"] for r in rows)  # it is listed first, as the worst
    from ndso.outcome import EXIT_CODES

    assert main(argv[1:] + ["--out", str(tmp_path / "alone"), "--quiet"]) == EXIT_CODES[row["outcome"]]
    alone = json.loads((tmp_path / "alone" / "summary.json").read_text())["4.5"]
    assert max(alone["max_position_error_m"].values()) == row["max_error_m"]
    assert alone["drift_rad"]["L"] + alone["drift_rad"]["R"] == row["drift_rad"]
    assert max(alone["max_limit_excess"].values()) == max(row[f"excess_{lv}"] for lv in ("angle", "velocity",
                                                                                           "acceleration"))
    assert alone["outcome"]["class"] == row["outcome"]
    # without --count the same folder takes the rest
    assert main(["sweep", str(spec_file), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "1 runs computed now, 3 were already stored" in text
    assert "4 runs: " in text and "not run" not in text and "Failure rate (runs not in" in text  # complete again
    assert (out / "summary.md").read_text().splitlines()[2].startswith("4 runs: ")


def test_interrupted_sweep_says_how_far_it_got(tmp_path, capsys, monkeypatch):
    import ndso.sweep as sweep_pkg
    from ndso.sweep import SweepInterrupted

    def interrupted(*a, **k):
        raise SweepInterrupted(481, 1000)

    monkeypatch.setattr(sweep_pkg, "run_sweep", interrupted)
    assert main(["sweep", str(write(tmp_path, SMALL)), "--out", str(tmp_path / "o"), "--quiet"]) == 130
    err = capsys.readouterr().err.strip()
    assert err == "ndso: stopped: 481 of 1000 stored; the same command resumes"


def _stopped_after(spec, out, n_before, n_now, monkeypatch):
    """A folder with ``n_before`` rows and their summary; a sweep into it that stores up to ``n_now`` and is stopped."""
    import ndso.sweep as sweep_pkg
    from ndso.sweep import RowStore, SweepInterrupted, write_sweep_report

    def add(rows):
        store = RowStore(out, spec.name, spec.hash)
        store.set_meta("runs", str(len(spec.runs)))
        for rid, params, seed in rows:
            store.add({"run_id": rid, "params": params, "seed": seed, "status": "error", "error": "x",
                       "wall_time_s": 0.0, "outcome": "error", "flags": ["error"]}, 1)  # fmt: skip
        store.close()

    add(spec.tasks()[:n_before])
    write_sweep_report(out)  # what the earlier invocation, a complete one, left

    def stopped(*a, **k):  # rows stored, then Ctrl-C
        add(spec.tasks()[n_before:n_now])
        raise SweepInterrupted(n_now, len(spec.runs))

    monkeypatch.setattr(sweep_pkg, "run_sweep", stopped)


def test_a_stopped_sweep_rewrites_its_summary_from_the_rows_stored(tmp_path, capsys, monkeypatch):
    # summary.md still said "2 of 8 runs" (the earlier invocation's) with 5 rows stored
    spec_file = write(tmp_path, SMALL)
    out = tmp_path / "o"
    _stopped_after(load_sweep(spec_file), out, 2, 5, monkeypatch)
    assert (out / "summary.md").read_text().splitlines()[2].startswith("2 of 8 runs: 2 error; 6 not run")
    assert main(["sweep", str(spec_file), "--out", str(out), "--quiet"]) == 130
    assert capsys.readouterr().err.strip() == "ndso: stopped: 5 of 8 stored; the same command resumes"
    md = (out / "summary.md").read_text().splitlines()
    assert md[2] == "5 of 8 runs: 5 error; 3 not run (--count, or the sweep stopped early)"
    csv_text = (out / "summary.csv").read_text()
    assert "sweep_runs,done,8,5" in csv_text and "sweep_runs,not run,8,3" in csv_text


@pytest.mark.parametrize("meanwhile", [KeyboardInterrupt, ValueError])  # a second Ctrl-C, a figure's error
def test_a_second_ctrl_c_while_the_summary_is_rewritten_leaves_none_rather_than_a_stale_one(
    tmp_path, capsys, monkeypatch, meanwhile
):
    import ndso.sweep as sweep_pkg

    spec_file = write(tmp_path, SMALL)
    out = tmp_path / "o"
    _stopped_after(load_sweep(spec_file), out, 2, 5, monkeypatch)
    for figure in ("distribution.png", "map.png"):  # an earlier invocation's figures
        (out / figure).write_bytes(b"old figure")

    def second_ctrl_c(folder, fmt="png"):
        raise meanwhile

    monkeypatch.setattr(sweep_pkg, "write_sweep_report", second_ctrl_c)
    assert main(["sweep", str(spec_file), "--out", str(out), "--quiet"]) == 130  # still the stop's exit status
    assert capsys.readouterr().err.strip() == "ndso: stopped: 5 of 8 stored; the same command resumes"
    assert not (out / "summary.md").exists() and not (out / "summary.csv").exists()
    assert not (out / "distribution.png").exists() and not (out / "map.png").exists()
    assert len(stored(out)) == 5


def test_a_report_removes_a_figure_it_no_longer_draws(tmp_path, monkeypatch):
    """No run finished: no distribution figure, and an earlier report's is not left to describe other rows."""
    from ndso.sweep import write_sweep_report

    spec_file = write(tmp_path, SMALL)
    out = tmp_path / "o"
    _stopped_after(load_sweep(spec_file), out, 2, 5, monkeypatch)  # every row an error
    (out / "distribution.png").write_bytes(b"an earlier report's")
    drawn = write_sweep_report(out)
    assert "distribution" not in drawn and not (out / "distribution.png").exists()


def test_ctrl_c_stops_with_one_line_and_exit_130(tmp_path):
    spec_file = write(tmp_path, SMALL.replace("duration: [4, 1.0e+9]", "rho_p: [0.5, 1, 2]"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ndso", "sweep", str(spec_file), "--out", str(out), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while time.time() < deadline:
        try:
            if (out / "rows.sqlite").exists() and len(stored(out)) >= 2:
                break
        except sqlite3.OperationalError:
            pass
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    _, err = proc.communicate(timeout=120)
    n = len(stored(out))
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert f"ndso: stopped: {n} of 12 stored; the same command resumes" in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines == [f"ndso: stopped: {n} of 12 stored; the same command resumes"], err


def test_every_shipped_experiment_passes_its_own_section_checks_again():
    # a sweep checks its values on the base as validated: a base must not be refused by itself
    from ndso.config.build import shipped_ids, shipped_path
    from ndso.config.loader import load_yaml
    from ndso.config.schema import SECTIONS, validate_experiment, validate_sections
    from ndso.sweep import apply_params

    for exp_id in shipped_ids():
        doc = validate_experiment(load_yaml(shipped_path(exp_id)))
        validate_sections(apply_params(doc, {}, None), SECTIONS, "x.yaml", 1)
    doc["scheme"]["beta"] = 0.0
    with pytest.raises(ConfigError, match=r"^x\.yaml:1: scheme\.beta must be positive, got 0\.0$"):
        validate_sections(doc, SECTIONS, "x.yaml", 1)
