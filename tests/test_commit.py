"""A run's files reach its output folder in one step (ndso.report.commit): an interruption or an error
leaves the previous results whole, a diverged re-run leaves nothing that describes the run before it."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ndso.cli import main
from ndso.report import commit as commit_mod
from ndso.report.commit import commit

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _tree(folder) -> dict:
    """Every file under ``folder`` (hidden ones too) and its text."""
    return {p.relative_to(folder).as_posix(): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()}


def _old_and_new(tmp_path):
    """An output folder holding an earlier run (A, a report, a summary), and a staged new run."""
    out = tmp_path / "out"
    (out / "A").mkdir(parents=True)
    (out / "A" / "result.npz").write_text("old A")
    (out / "A" / "setup.json").write_text("old setup")
    (out / "report.md").write_text("old report")
    (out / "summary.json").write_text("old summary")
    stage = out / ".staging-x"
    (stage / "A").mkdir(parents=True)
    (stage / "A" / "result.npz").write_text("new A")
    (stage / "tables").mkdir()
    (stage / "tables" / "t.md").write_text("new table")
    (stage / "summary.json").write_text("new summary")
    return out, stage


def test_commit_replaces_whole_items_puts_the_summary_last_and_removes_stale_ones(tmp_path, monkeypatch):
    out, stage = _old_and_new(tmp_path)
    order = []
    real = os.replace
    monkeypatch.setattr(commit_mod.os, "replace", lambda a, b: (order.append((str(a), str(b))), real(a, b)))
    commit(out, stage, ("report.md", "report.html", "tables"))
    # A replaced whole (its old setup.json gone), the stale report gone, the new tables there
    assert _tree(out) == {"A/result.npz": "new A", "summary.json": "new summary", "tables/t.md": "new table"}
    assert sorted(p.name for p in out.iterdir()) == [".staging-x", "A", "summary.json", "tables"]
    assert not any(stage.iterdir())  # the stage is left empty; nothing aside is left either
    placed = [b for a, b in order if ".staging-x" in a]
    assert placed[-1] == str(out / "summary.json")  # the summary comes last
    assert all(".staging-x" not in b for a, b in order)  # never into the stage: the old goes aside


def test_an_error_halfway_puts_every_item_back(tmp_path, monkeypatch):
    out, stage = _old_and_new(tmp_path)
    before = _tree(out)
    real, calls = os.replace, []

    def fail_on_the_fifth(a, b):
        calls.append(a)
        if len(calls) == 5:  # after the old items went aside and the first new ones came in
            raise PermissionError(13, "Permission denied", str(b))
        real(a, b)

    monkeypatch.setattr(commit_mod.os, "replace", fail_on_the_fifth)
    with pytest.raises(PermissionError):
        commit(out, stage, ("report.md",))
    assert _tree(out) == before  # the old results and the staged files, each where it was
    assert sorted(p.name for p in out.iterdir()) == [".staging-x", "A", "report.md", "summary.json"]


def test_where_putting_back_fails_too_the_old_items_are_kept_and_named(tmp_path, monkeypatch):
    out, stage = _old_and_new(tmp_path)
    real, calls = os.replace, []

    def fail_on_the_fifth_and_sixth(a, b):  # the fifth moves a new item in; the sixth puts it back
        calls.append(a)
        if len(calls) in (5, 6):
            raise PermissionError(13, "Permission denied", str(b))
        real(a, b)

    monkeypatch.setattr(commit_mod.os, "replace", fail_on_the_fifth_and_sixth)
    with pytest.raises(OSError, match=r"could not put back A .* after PermissionError.*previous results") as info:
        commit(out, stage, ("report.md",))
    assert isinstance(info.value.__cause__, PermissionError)
    aside = [p for p in out.iterdir() if p.name.startswith(".replaced-")]
    assert len(aside) == 1 and str(aside[0]) in str(info.value)
    kept = {**_tree(out)}
    # every old file is still somewhere under out: back in place or in the folder the error names
    for name, text in {"A/result.npz": "old A", "A/setup.json": "old setup", "report.md": "old report",
                       "summary.json": "old summary"}.items():  # fmt: skip
        assert kept.get(name) == text or kept.get(f"{aside[0].name}/{name}") == text, name
    # no summary in place describes the folder, which is not whole: the old one stays aside
    assert "summary.json" not in kept and kept[f"{aside[0].name}/summary.json"] == "old summary"
    assert kept["report.md"] == "old report"  # what could come back did


def test_ctrl_c_during_the_swap_does_not_cut_it_and_the_handler_comes_back(tmp_path, monkeypatch):
    out, stage = _old_and_new(tmp_path)
    real = os.replace

    def interrupted(a, b):
        os.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C between two renames
        real(a, b)

    monkeypatch.setattr(commit_mod.os, "replace", interrupted)
    commit(out, stage, ("report.md",))  # not interrupted
    assert (out / "summary.json").read_text() == "new summary" and (out / "A" / "result.npz").read_text() == "new A"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)


def test_a_diverged_rerun_leaves_no_file_of_the_run_before_it(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "4.4", "--set", "duration=0.2", "--out", str(out), "--quiet"]) == 3  # limit-broken, files
    capsys.readouterr()
    assert (out / "4.4" / "result.npz").is_file() and (out / "report.md").is_file()
    assert main(["run", "4.4", "--set", "rho_p=1e9", "--out", str(out), "--quiet"]) == 4
    captured = capsys.readouterr()
    assert "diverged" in captured.out and captured.err == ""  # no NumPy overflow warnings beside the line
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert json.loads((out / "summary.json").read_text())["4.4"]["outcome"]["class"] == "diverged"
    assert main(["view", str(out)]) == 2  # nothing to view: said in one line
    assert capsys.readouterr().err.count("\n") == 1


def test_a_result_file_cut_short_is_bad_input_naming_the_file(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "4.4", "--set", "duration=0.2", "--out", str(out), "--quiet", "--no-figures"]) == 3
    npz = out / "4.4" / "result.npz"
    npz.write_bytes(npz.read_bytes()[:5000])
    capsys.readouterr()
    assert main(["view", str(out / "4.4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "result.npz" in err and "not an .npz archive" in err
    npz.write_text('{"not": "an archive"}')  # NumPy would read it as a pickle and suggest allow_pickle
    assert main(["view", str(out / "4.4")]) == 2
    err = capsys.readouterr().err
    assert "not an .npz archive" in err and "pickle" not in err


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups (POSIX)")
def test_ctrl_c_to_reproduce_and_its_workers_is_one_line_and_leaves_no_folder(tmp_path):
    """The terminal's Ctrl-C reaches every process of the command: the workers end silently."""
    out = tmp_path / "new"
    proc = subprocess.Popen([sys.executable, "-m", "ndso", "reproduce", "--out", str(out), "--only", "4.1-set4",
                             "4.2", "4.3"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(out.glob(".staging-*")):  # the workers are under way
        time.sleep(0.05)
    time.sleep(1.0)  # the workers importing Numba, or running
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith("ndso: interrupted")
    assert not out.exists()  # the folder made for the results goes again


def _session_members(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError):
                continue
            if int(fields[3]) == sid and fields[0] != "Z":  # fields: state, ppid, pgrp, session
                out.append(int(d))
    return out


@pytest.mark.parametrize("after_s", [0.0, 1.0])  # while the workers start; while they run
def test_sigterm_to_reproduce_stops_it_as_ctrl_c_does_workers_included(tmp_path, after_s):
    """``kill <pid>`` (SIGTERM to the command alone): one line, exit 143, no folder, no worker left."""
    out = tmp_path / "new"
    proc = subprocess.Popen([sys.executable, "-m", "ndso", "reproduce", "--out", str(out), "--only", "4.1-set4",
                             "4.2", "4.3"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(out.glob(".staging-*")):
        time.sleep(0.05)
    time.sleep(after_s)
    proc.terminate()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("ndso: terminated (SIGTERM); nothing partial was written")
    assert not out.exists()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and _session_members(proc.pid):
        time.sleep(0.1)
    assert _session_members(proc.pid) == []


def test_a_staging_folder_left_by_a_killed_process_goes_at_the_next_run(tmp_path):
    from ndso.report.commit import new_stage

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()  # fmt: skip
    host = commit_mod._owner().rsplit(".", 1)[0]
    left = tmp_path / f".staging-{host}.{dead}-abc"
    (left / "A").mkdir(parents=True)
    (left / "A" / "trajectory.csv").write_text("half")
    aside = tmp_path / ".replaced-xyz"  # old results a failed put-back kept: never touched
    aside.mkdir()
    mine = tmp_path / f".staging-{host}.{os.getpid()}-def"  # a live process's (this one's)
    mine.mkdir()
    elsewhere = tmp_path / f".staging-another_host.{dead}-ghi"  # its pids are not this machine's
    elsewhere.mkdir()
    stage = new_stage(tmp_path)
    assert stage.name.startswith(f".staging-{host}.{os.getpid()}-") and stage.is_dir()
    assert not left.exists() and aside.exists() and mine.exists() and elsewhere.exists()


def test_a_ctrl_c_after_the_results_are_in_place_says_so(tmp_path, capsys, monkeypatch):
    """Not "previous results are untouched": the new ones were written, whole."""
    from ndso.report import reproduce as rep

    real = rep.commit

    def commit_then_ctrl_c(*a, **k):
        real(*a, **k)
        raise KeyboardInterrupt

    monkeypatch.setattr(rep, "commit", commit_then_ctrl_c)
    out = tmp_path / "out"
    assert main(["run", "4.1-set4", "--out", str(out), "--no-figures", "--quiet"]) == 130
    err = capsys.readouterr().err.strip()
    assert err == f"ndso: interrupted after the results were written, whole, to {out}", err
    assert json.loads((out / "summary.json").read_text())["4.1-set4"]["outcome"]["ok"]
    monkeypatch.setattr(rep, "commit", real)  # the next command of this process starts afresh
    monkeypatch.setattr(rep, "run_experiments", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main(["run", "4.1-set4", "--out", str(tmp_path / "other"), "--no-figures", "--quiet"]) == 130
    assert "nothing partial was written" in capsys.readouterr().err


def test_stopped_workers_have_ended_when_stop_workers_returns():
    """Python 3.14's ``terminate_workers`` only sends the signal: the wait is ours, so that no worker
    still writes into the staging folder when it is removed."""
    import multiprocessing

    from ndso.report.reproduce import _stop_workers

    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=time.sleep, args=(60,)) for _ in range(2)]
    for p in procs:
        p.start()

    class Pool314:  # terminate_workers as 3.14 has it: a signal to each, no wait
        _processes = {p.pid: p for p in procs}

        def terminate_workers(self):
            for p in self._processes.values():
                os.kill(p.pid, signal.SIGTERM)

    _stop_workers(Pool314())
    assert all(p.exitcode == -signal.SIGTERM for p in procs)


def test_the_folders_made_for_results_that_never_came_go_again_parents_too(tmp_path):
    from ndso.report.reproduce import _folder_for_results

    out = tmp_path / "new" / "a" / "b"
    with pytest.raises(KeyboardInterrupt), _folder_for_results(out):
        assert out.is_dir()
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    # one that holds a file (a diverged run's summary) stays, and so do its parents
    with pytest.raises(RuntimeError), _folder_for_results(out):
        (out / "summary.json").write_text("{}")
        raise RuntimeError("diverged")
    assert (out / "summary.json").exists()


def test_a_folder_that_was_never_made_is_passed_over_and_its_made_parents_still_go(tmp_path):
    from ndso._folders import missing_dirs, remove_empty

    dirs = missing_dirs(tmp_path / "new" / ("x" * 300))  # the innermost name is too long to make
    with pytest.raises(OSError):
        dirs[0].mkdir(parents=True)
    assert (tmp_path / "new").is_dir()
    remove_empty(dirs)
    assert list(tmp_path.iterdir()) == []
