"""report.parallel.beside: a forked child writes its files while this process works; what the caller
sees is what doing both here would give (files complete, errors raised here, nothing stray)."""

import os
import signal
import threading
import time

import pytest

from ndso.cli import main
from ndso.report import parallel
from ndso.result import atomic_write

needs_fork = pytest.mark.skipif(not parallel.can_fork(), reason="no fork here (not Linux, one core, or threads)")


@pytest.fixture(autouse=True)
def _a_core_is_free(monkeypatch):
    """Fork whatever the machine's load (spare_core reads it at the moment): the tests say where work ran."""
    monkeypatch.setattr(parallel, "spare_core", lambda: True)


def _write(path, text):
    def write(tmp):
        with open(tmp, "w") as fh:
            fh.write(text)

    atomic_write(path, write)


@needs_fork
def test_the_child_writes_its_file_while_here_runs_and_here_s_value_comes_back(tmp_path):
    me = os.getpid()
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    value = parallel.beside(lambda: _write(a, str(os.getpid())), lambda: _write(b, "here") or 7, (a,))
    assert value == 7 and b.read_text() == "here"
    assert int(a.read_text()) != me  # written by the child
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


@needs_fork
def test_a_failing_child_is_run_again_here_and_its_error_is_raised_here(tmp_path):
    me = os.getpid()
    a = tmp_path / "a.txt"

    def only_here():  # fails in the child, succeeds here: the parent's second run writes the file
        if os.getpid() != me:
            raise RuntimeError("not here")
        _write(a, "parent")

    assert parallel.beside(only_here, lambda: "done", (a,)) == "done"
    assert a.read_text() == "parent"

    def always():
        raise ValueError(f"bad figure in {'child' if os.getpid() != me else 'parent'}")

    with pytest.raises(ValueError, match="bad figure in parent"):
        parallel.beside(always, lambda: None, (a,))


@needs_fork
def test_a_child_killed_mid_write_leaves_no_stray_file(tmp_path):
    me = os.getpid()
    a = tmp_path / "a.txt"

    def job():
        if os.getpid() != me:  # the child: a temporary file as atomic_write names it, then a crash
            (tmp_path / ".a.txt.half").write_text("half")
            os.kill(os.getpid(), signal.SIGKILL)
        _write(a, "complete")

    parallel.beside(job, lambda: None, (a,))
    assert a.read_text() == "complete"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


@needs_fork
def test_an_error_here_stops_the_child_at_once_and_goes_on():
    t0 = time.perf_counter()
    with pytest.raises(KeyError):
        parallel.beside(lambda: time.sleep(60), lambda: {}["missing"])
    assert time.perf_counter() - t0 < 30  # the child was stopped, not waited for
    with pytest.raises(ChildProcessError):
        os.waitpid(-1, os.WNOHANG)  # and reaped: no child left


def test_with_another_thread_running_both_run_here(tmp_path):
    me = os.getpid()
    stop = threading.Event()
    th = threading.Thread(target=stop.wait)
    th.start()
    try:
        assert not parallel.can_fork()
        a = tmp_path / "a.txt"
        assert parallel.beside(lambda: _write(a, str(os.getpid())), lambda: 1, (a,)) == 1
        assert int(a.read_text()) == me
    finally:
        stop.set()
        th.join()


@needs_fork
def test_a_figure_that_fails_in_the_child_is_reported_as_the_run_s_error(tmp_path, monkeypatch, capsys):
    import ndso.report.reproduce as rp

    def broken(*args, **kwargs):
        raise RuntimeError("joints figure broke")

    monkeypatch.setattr(rp, "figure_joints", broken)
    out = tmp_path / "o"
    assert main(["run", "4.1-set4", "--set", "duration=0.2", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "RuntimeError: joints figure broke" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())  # nothing reported as complete, no staging left


def test_with_every_core_busy_both_run_here(tmp_path, monkeypatch):
    me = os.getpid()
    monkeypatch.setattr(parallel, "spare_core", lambda: False)
    a = tmp_path / "a.txt"
    assert parallel.beside(lambda: _write(a, str(os.getpid())), lambda: 2, (a,)) == 2
    assert int(a.read_text()) == me


def test_a_core_is_spare_while_fewer_tasks_run_than_there_are_cores():
    assert parallel._spare("0.31 0.40 0.52 1/153 4242", 2)  # this process alone
    assert not parallel._spare("2.95 3.10 3.40 2/160 4242", 2)  # this process and another
    assert parallel._spare("2.95 3.10 3.40 3/160 4242", 4)
    assert parallel._spare("unreadable", 2)  # unknown: as before, fork


def test_a_fork_that_fails_runs_both_here(tmp_path, monkeypatch):
    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(parallel.os, "fork", no_fork)
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    assert parallel.beside(lambda: _write(a, "job"), lambda: _write(b, "here") or 3, (a,)) == 3
    assert a.read_text() == "job" and b.read_text() == "here"
    import gc

    assert gc.get_freeze_count() == 0  # nothing left frozen out of collections
