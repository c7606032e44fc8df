"""report.parallel.beside: a forked child writes its files while this process works; what the caller
sees is what doing both here would give (files complete, errors raised here, nothing stray)."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from ndso.cli import main
from ndso.report import parallel
from ndso.result import atomic_write

needs_fork = pytest.mark.skipif(not parallel.can_fork(), reason="no fork here (not Linux, one core, or threads)")


@pytest.fixture(autouse=True)
def _a_core_is_free(monkeypatch):
    """Fork whatever the machine's load (spare_core reads it at the moment): the tests say where work ran."""
    monkeypatch.setattr(parallel, "spare_core", lambda: True)
    yield
    parallel.stop_painter()  # a test that failed between start_painter and paint leaves no painter to the next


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


def _count_forks(monkeypatch) -> list[int]:
    """The pids of the children ``ndso.report.parallel`` forks from now on (in this test), in order."""
    forked, real_fork = [], os.fork

    def fork():
        pid = real_fork()
        if pid:
            forked.append(pid)
        return pid

    monkeypatch.setattr(parallel.os, "fork", fork)
    return forked


@needs_fork
def test_an_error_here_stops_the_child_at_once_and_goes_on(monkeypatch):
    forked = _count_forks(monkeypatch)
    t0 = time.perf_counter()
    with pytest.raises(KeyError):
        parallel.beside(lambda: time.sleep(60), lambda: {}["missing"])
    assert time.perf_counter() - t0 < 30  # the child was stopped, not waited for
    assert len(forked) == 1
    with pytest.raises(ChildProcessError):  # and reaped
        os.waitpid(forked[0], os.WNOHANG)
    _no_child_left()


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
    import ndso.report.figures as figures

    def broken(*args, **kwargs):
        raise RuntimeError("joints figure broke")

    monkeypatch.setattr(figures, "figure_joints", broken)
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


# --- the painter: forked before Numba's imports, given one job later ---


def _pid_into(path):
    _write(path, str(os.getpid()))


def _fail_in_painter(parent, path):
    if os.getpid() != parent:
        raise RuntimeError("not in the painter")
    _write(path, "parent")


def _crash_mid_write(parent, path):
    if os.getpid() != parent:
        (path.parent / f".{path.name}.half").write_text("half")
        os.kill(os.getpid(), signal.SIGKILL)
    _write(path, "complete")


def _fail_everywhere(parent, path):
    raise ValueError(f"bad figure in {'painter' if os.getpid() != parent else 'parent'}")


def _children() -> set[int]:
    """This process's children, running or not yet reaped (Linux's /proc/<pid>/task/<tid>/children)."""
    pids: set[int] = set()
    for tid in os.listdir(f"/proc/{os.getpid()}/task"):
        with open(f"/proc/{os.getpid()}/task/{tid}/children") as fh:
            pids |= {int(p) for p in fh.read().split()}
    return pids


@pytest.fixture(autouse=True)
def _children_before():
    """The children this process had before the test (other tests' spawn start a resource tracker)."""
    global _BEFORE
    _BEFORE = _children() if os.path.isdir("/proc/self/task") else set()
    yield


_BEFORE: set[int] = set()


def _no_child_left():
    """No child the test made is left, running or unreaped."""
    assert _children() <= _BEFORE


@needs_fork
def test_the_painter_runs_its_job_and_wait_returns_once_the_file_is_there(tmp_path):
    a = tmp_path / "a.txt"
    assert parallel.start_painter(lambda: None)
    assert not parallel.start_painter(lambda: None)  # one painter at a time
    painting = parallel.paint(_pid_into, (a,), (a,))
    assert painting is not None
    painting.wait()
    assert int(a.read_text()) != os.getpid()  # written by the painter
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    assert parallel.paint(_pid_into, (a,)) is None  # its one job given: none waits now
    assert not os.path.exists(painting.sent)  # the job's pickle is gone
    _no_child_left()


@needs_fork
def test_a_failing_painter_has_its_job_run_here_and_its_error_raised_here(tmp_path):
    a = tmp_path / "a.txt"
    assert parallel.start_painter(lambda: None)
    parallel.paint(_fail_in_painter, (os.getpid(), a), (a,)).wait()
    assert a.read_text() == "parent"
    assert parallel.start_painter(lambda: None)
    painting = parallel.paint(_fail_everywhere, (os.getpid(), a), (a,))
    with pytest.raises(ValueError, match="bad figure in parent"):
        painting.wait()
    _no_child_left()


@needs_fork
def test_a_painter_killed_mid_write_leaves_no_stray_file(tmp_path):
    a = tmp_path / "a.txt"
    assert parallel.start_painter(lambda: None)
    parallel.paint(_crash_mid_write, (os.getpid(), a), (a,)).wait()
    assert a.read_text() == "complete"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


@needs_fork
def test_a_painter_whose_imports_fail_has_its_job_run_here(tmp_path):
    def broken_imports():
        raise ImportError("no plotting library")

    a = tmp_path / "a.txt"
    assert parallel.start_painter(broken_imports)
    time.sleep(0.2)  # most likely gone before its job is sent: the send must not fail then
    parallel.paint(_pid_into, (a,), (a,)).wait()
    assert int(a.read_text()) == os.getpid()
    _no_child_left()


@needs_fork
def test_a_painter_given_no_job_is_stopped_at_once():
    t0 = time.perf_counter()
    assert parallel.start_painter(lambda: time.sleep(60))
    parallel.stop_painter()
    assert time.perf_counter() - t0 < 30  # stopped, not waited for
    _no_child_left()
    parallel.stop_painter()  # nothing to stop: nothing happens


def _sleep_in_both(pid_file):
    def child():
        pid_file.write_text(str(os.getpid()))
        time.sleep(60)

    parallel.beside(child, lambda: time.sleep(60), busy=True)


def _gone(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[-1].startswith("Z")  # a zombie left to its new parent: stopped
    except FileNotFoundError:
        return True


@needs_fork
def test_stopping_a_painter_stops_the_child_it_forked_for_its_job_too(tmp_path):
    pid_file = tmp_path / "child.pid"
    assert parallel.start_painter(lambda: None)
    painting = parallel.paint(_sleep_in_both, (pid_file,))
    for _ in range(300):
        if pid_file.exists() and pid_file.read_text():
            break
        time.sleep(0.05)
    child = int(pid_file.read_text())
    painting.stop()
    for _ in range(100):
        if _gone(child):
            break
        time.sleep(0.05)
    assert _gone(child)
    _no_child_left()


def test_with_every_core_busy_no_painter_starts(monkeypatch):
    monkeypatch.setattr(parallel, "spare_core", lambda: False)
    assert not parallel.start_painter(lambda: None)
    assert parallel.paint(_pid_into, ("unused",)) is None


@needs_fork
def test_the_painter_of_ndso_run_loads_no_numba_and_draws_the_same_figures(tmp_path):
    """`ndso run` with figures: the painter (forked before Numba's import) draws without Numba, and
    the figures, series and summary are the files that drawing them here gives."""
    code = (
        "import sys, json; from ndso.report import parallel, figures; parallel.spare_core = lambda: True; "
        "real = figures.run_figures\n"
        "def spy(*args):\n"
        "    open(sys.argv[2], 'w').write(json.dumps(['numba' in sys.modules, 'ndso.robot' in sys.modules]))\n"
        "    real(*args)\n"
        "figures.run_figures = spy\n"
        "if sys.argv[3] == 'here': parallel.can_fork = lambda: False\n"
        "from ndso.cli import main; sys.exit(main(['run', '4.1-set4', '--out', sys.argv[1], "
        "'--quiet']))"
    )
    runs = {}
    for where in ("painter", "here"):
        out, spied = tmp_path / where, tmp_path / f"{where}.json"
        proc = subprocess.run([sys.executable, "-c", code, str(out), str(spied), where], capture_output=True,
                              text=True)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        runs[where] = out / "4.1-set4"
    assert json.loads((tmp_path / "painter.json").read_text()) == [False, False]
    assert not (tmp_path / "here.json").exists()  # without a fork nothing is handed to a painter
    for name in ("3d.png", "path.png", "joints.png", "error.png", "trajectory.csv", "setup.json"):
        assert (runs["painter"] / name).read_bytes() == (runs["here"] / name).read_bytes(), name


def test_a_write_onto_a_folder_names_the_file_not_its_temporary_copy(tmp_path):
    (tmp_path / "summary.json").mkdir()
    with pytest.raises(OSError) as info:
        atomic_write(tmp_path / "summary.json", lambda tmp: open(tmp, "w").close())
    assert info.value.filename == str(tmp_path / "summary.json")
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary file left


@pytest.fixture(scope="module")
def short_run():
    """A 0.3 s pentagram run (301 recorded instants)."""
    from ndso.config import build_experiment, load_experiment
    from ndso.sweep import apply_params

    return build_experiment(apply_params(load_experiment("4.1-set4").spec, {"duration": 0.3}, None)).run()


def test_consecutive_pieces_of_the_csv_rows_are_the_whole_file(tmp_path, short_run):
    import io

    short_run.to_csv(tmp_path / "t.csv")
    pieces = []
    for start, stop in ((0, 1), (1, 150), (150, None)):
        buf = io.StringIO(newline="")
        short_run.write_csv_rows(buf, start, stop)
        pieces.append(buf.getvalue())
    whole = (tmp_path / "t.csv").read_bytes()
    assert "".join(pieces).encode() == whole
    assert pieces[0].count("\r\n") == 2 and pieces[0].startswith("t,")  # the header and one row
    assert whole.count(b"\r\n") == len(short_run.series["t"]) + 1


@needs_fork
@pytest.mark.parametrize("child", ["writes", "fails", "two-instants"])
def test_the_series_split_over_two_processes_are_the_files_written_in_turn(tmp_path, short_run, monkeypatch, child):
    from ndso.report import reproduce

    if child == "two-instants":  # the first piece has no row, only the header: the file has it once
        from ndso.config import build_experiment, load_experiment
        from ndso.sweep import apply_params

        short_run = build_experiment(apply_params(load_experiment("4.1-set4").spec, {"duration": 0.001}, None)).run()
        assert int(len(short_run.series["t"]) * reproduce.CSV_SHARE_HERE) == 0
    forked = _count_forks(monkeypatch)
    monkeypatch.setattr(parallel, "spare_core", lambda: True)  # a busy host would keep both pieces here
    here, split = tmp_path / "here", tmp_path / "split"
    here.mkdir(), split.mkdir()
    short_run.to_csv(here / "trajectory.csv")
    short_run.save(here / "result.npz")
    if child == "fails":  # the child's rows fail in the child only: they are written again here
        me, real = os.getpid(), type(short_run).write_csv_rows

        def only_here(self, fh, start=0, stop=None, header=None):
            if os.getpid() != me:
                raise RuntimeError("not in the child")
            real(self, fh, start, stop, header)

        monkeypatch.setattr(type(short_run), "write_csv_rows", only_here)
    reproduce._series_split(split, short_run)
    assert len(forked) == 1  # the rows were split over two processes
    assert (split / "trajectory.csv").read_bytes() == (here / "trajectory.csv").read_bytes()
    assert sorted(p.name for p in split.iterdir()) == ["result.npz", "setup.json", "trajectory.csv"]
    with np.load(split / "result.npz") as a, np.load(here / "result.npz") as b:
        assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
