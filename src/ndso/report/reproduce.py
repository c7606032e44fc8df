"""Run experiments and write their series, figures, tables, summary and report into one folder."""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .._folders import missing_dirs, remove_empty
from .._interrupts import stops_held
from ..config import Experiment, load_experiment, shipped_ids
from ..exceptions import ConfigError
from ..outcome import EXCESS_TOL, EXIT_INTERRUPTED, classify
from ..result import SimulationResult, atomic_write
from .claims import judge, monte_carlo_claims
from .commit import SUMMARY, commit, new_stage
from .cycles import cycle_drift, cycle_table, cycles_of, figure_cycles
from .figures import (
    arms_scene,
    figure_compare,
    plt,
    run_figures,
    run_figures_3d_path,
    run_figures_joints_error,
    save,
)
from .parallel import beside, paint
from .robustness import (
    CHECK_SEEDS,
    check_seeds,
    figure_margin,
    load_study,
    margin_separation,
    monte_carlo,
    seeds_to_check,
)
from .tables import PAPER_TABLE_OF, drift_table

__all__ = ["reproduce", "run_experiments", "summary_entry", "ProgressLine", "COMPARISONS", "MONTE_CARLO_OF",
           "default_jobs", "kernels_cached", "compile_notice", "COMPILE_NOTICE", "run_label"]  # fmt: skip

#: experiment id → the sweep file of its stored Monte Carlo study (rows in ndso/data)
MONTE_CARLO_OF = {"4.5": "examples/sweeps/robustness_4.5.yaml"}

#: (name, experiment a, experiment b, quantity, the paper's figures): the paper's comparisons
COMPARISONS = (
    ("set1_vs_set4_drift", "4.1-set1", "4.1-set4", "drift", "Fig. 3A vs 3B (there in 3-D)"),
    ("set2_vs_set4_acceleration", "4.1-set2", "4.1-set4", "ddq", "Fig. 4E vs 5E"),
    ("set3_vs_set4_error", "4.1-set3", "4.1-set4", "error", "Fig. 6A vs 7A"),
    ("pinv_vs_ndso_acceleration", "4.4", "4.3", "ddq", "Fig. 10A vs 10B"),
    ("pinv_vs_ndso_error", "4.4", "4.3", "error", "Fig. 10C vs 10D"),
)


class ProgressLine:
    """A one-line progress display on stderr (rewritten in place on a terminal)."""

    #: whether :func:`compile_notice` has looked (and said it where the kernels were not cached)
    compile_noticed = False

    def __init__(self, stream=None, quiet: bool = False):
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = -1.0
        self._open = False  # a terminal line written without its newline yet

    def __call__(self, text: str, fraction: float | None = None, done: bool = False) -> None:
        """Show ``text`` and the fraction done (in [0, 1]); ``done`` ends the line."""
        if self.quiet:
            return
        pct = "" if fraction is None else f" {100 * fraction:5.1f}%"
        if self.tty:
            self.stream.write(f"\r\033[K{text}{pct}")
            self._open = not done
            if done:
                self.stream.write("\n")
        elif done or fraction is None or fraction - self._last >= 0.25:
            self.stream.write(f"{text}{pct}\n")
            self._last = -1.0 if done else (fraction or 0.0)
        self.stream.flush()

    def close(self) -> None:
        """End a terminal line left open, so that what is printed next starts on a line of its own."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


def _writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".ndso-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"cannot write to output folder {os.fspath(out)!r}: {exc.strerror or exc}") from exc


@contextmanager
def _folder_for_results(out: Path) -> Iterator[None]:
    """``out`` made where it is missing (with its missing parents), and checked writable; where
    the check or what the block does fails or is interrupted, the folders made here go again if
    nothing was written into them (a diverged run's summary, a file of the user's: kept)."""
    made = missing_dirs(out)
    try:
        _writable(out)
        yield
    except BaseException:
        remove_empty(made)
        raise


#: what :func:`reproduce` writes into its folder besides the run folders and summary.json: an earlier
#: run's copy is replaced, or removed where this run writes none
_REPLACED = ("comparisons", "tables", "report.html", "report.md")
#: the files ndso writes into ``tables/`` and ``comparisons/``
_OWN_SUFFIXES = (".md", ".csv", ".png", ".svg", ".pdf")


def _check_folder(out: Path, ids: Sequence[str]) -> None:
    """Refuse ``out`` where writing the runs ``ids`` would replace or mix with what is not theirs: a
    run folder itself, the summary and report of other runs, a summary.json ndso did not write, a
    file or folder that is not a run folder (no result.npz) under a run's id, or ndso's own names
    holding what ndso never writes there. Checked before anything runs or is written."""
    if (out / "result.npz").is_file():
        raise ConfigError(f"{os.fspath(out)!r} is a run folder (it holds result.npz): a summary, report and run "
                          "folders written into it would mix with that run; choose another output folder "
                          "(--out)")  # fmt: skip
    summary = out / "summary.json"
    if summary.exists() or summary.is_symlink():
        try:
            old = json.loads(summary.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        if not isinstance(old, dict) or not all(isinstance(e, dict) and "outcome" in e for e in old.values()):
            raise ConfigError(f"{os.fspath(summary)!r} is not a summary written by ndso; move it away or choose "
                              "another output folder (--out)")  # fmt: skip
        other = [i for i in old if i not in ids]
        if other:
            shown = ", ".join(other[:4]) + (", ..." if len(other) > 4 else "")
            report = any((out / n).exists() for n in ("report.html", "report.md"))  # --no-figures: none
            what = "summary and report" if report else "summary"
            raise ConfigError(f"{os.fspath(out)!r} holds the {what} of {len(other)} other run(s) "
                              f"({shown}); writing {', '.join(ids)} there would replace them: choose another "
                              "output folder (--out), or remove that one")  # fmt: skip
    for i in ids:
        target = out / i
        if (target.exists() or target.is_symlink()) and not (target / "result.npz").is_file():
            raise ConfigError(f"{os.fspath(target)!r} exists and is not a run folder (it has no result.npz): move "
                              "it away or choose another output folder (--out)")  # fmt: skip
    for name in _REPLACED:  # ndso's own names: a report is a file, tables and figures a folder of them
        target = out / name
        folder = "." not in name
        if target.is_symlink() or not target.exists():
            continue
        theirs = target.is_dir() != folder or (folder and any(
            not f.is_file() or f.suffix not in _OWN_SUFFIXES for f in target.iterdir()))  # fmt: skip
        if theirs:
            raise ConfigError(f"{os.fspath(target)!r} is not one ndso wrote (a run writes its {name} there): move it "
                              "away or choose another output folder (--out)")  # fmt: skip


def kernels_cached() -> bool:
    """Whether Numba has cached this installation's compiled kernels: False on a first run, which compiles.

    Looks for the index file (``*.nbi``) of the QP terms' kernel, which every run compiles, where
    Numba's own cache locator keeps it (the package's ``__pycache__``, NUMBA_CACHE_DIR or the
    user-wide folder of an installed package). Building an experiment compiles a few small kernels
    first, so that any index file alone would not tell. A Numba without that (private) attribute
    counts as cached: no notice rather than a wrong one.
    """
    from ..scheme.terms import qp_terms

    index = getattr(getattr(getattr(qp_terms, "_cache", None), "_cache_file", None), "_index_path", None)
    return index is None or os.path.exists(index)


#: what a first run says before it compiles (`ndso run 4.1-set4` compiled for 65 s on a quiet two-core host)
COMPILE_NOTICE = "first run: compiling the numerical kernels (once, about 1-2 min on two cores; cached afterwards)"


def compile_notice(progress) -> None:
    """Say :data:`COMPILE_NOTICE` through ``progress`` if the kernels are not cached yet, once per ``progress``.

    Called before anything compiles (the command line calls it before it builds the experiment).
    """
    if progress is None or getattr(progress, "compile_noticed", False):
        return
    if not kernels_cached():
        progress(COMPILE_NOTICE, None, done=True)
    try:
        progress.compile_noticed = True
    except AttributeError:  # a bound method or a builtin: it may say it again
        pass


def default_jobs() -> int:
    """Worker processes of ``reproduce``: the machine's cores, at most 4 (1 where there is one core)."""
    return max(1, min(4, os.cpu_count() or 1))


def _label(exp: Experiment) -> str:
    """The label "ID: title" of an experiment, or its id alone where its file gives no title."""
    return run_label(exp.id, exp.spec.get("title", ""))


def run_label(run_id: str, title: str) -> str:
    """The label "ID: title", or whichever of the two is not empty."""
    return f"{run_id}: {title}" if run_id and title else run_id or title


def _cost(exp: Experiment) -> float:
    """A rough run time, to start the longest runs first: simulated seconds, ×4 without the
    repetitive criterion over cycles (its drift piles the joints on their limits, where the QP is
    infeasible and every network step is split).
    """
    sim = float(exp.spec.get("simulation", {}).get("duration", 4.0))
    slow = cycles_of(exp.spec) is not None and exp.spec.get("scheme", {}).get("repetitive") is False
    return sim * (4.0 if slow else 1.0)


def _run_spec(spec: dict, write: tuple[str, str | None] | None = None) -> tuple[SimulationResult, dict | None]:
    """Build and run one experiment; with ``write`` = (staging folder, format) also write its folder."""
    from .._lazy import numba_blas_alone
    from ..config import build_experiment

    numba_blas_alone()  # a worker process: as the command line does before its first kernel
    exp = build_experiment(spec)
    res = exp.run()
    return res, (None if write is None else write_experiment(Path(write[0]), exp, res, write[1]))


def _run_seed(spec: dict, seed: int) -> dict:
    from ..sweep.runner import run_one

    return run_one(spec, f"check-{seed}", {}, seed)


def run_experiments(
    experiments: Sequence[Experiment],
    progress: ProgressLine | None = None,
    jobs: int = 1,
    seeds: Sequence[tuple[dict, int]] = (),
    write: tuple[os.PathLike | str, str | None, Sequence[str]] | None = None,
) -> dict:
    """Run each experiment; returns id → result, and ("seed", n) → the sweep row of each
    ``(base spec, seed)`` in ``seeds`` (re-runs of stored Monte Carlo seeds). With ``write`` =
    (staging folder, figure format, ids), each of those ids' folder is written where it ran and
    ("figures", id) holds its figure paths; run here with figures, ("viewer", id) holds its 3-D
    viewer (made while the figures are drawn elsewhere).

    With ``jobs`` > 1 the runs are spread over that many processes, longest first (each run is
    deterministic, so where it runs does not change it); otherwise they run in order here, with a
    progress line per run, and each folder's figures are drawn partly in a forked child process
    while this one writes the series (:func:`write_experiment`).
    """
    out: dict = {}
    n = len(experiments) + len(seeds)

    def wants(exp_id: str) -> tuple[str, str | None] | None:
        return None if write is None or exp_id not in write[2] else (os.fspath(write[0]), write[1])

    if jobs <= 1 or n <= 1:
        for k, exp in enumerate(experiments):
            label = f"[{k + 1}/{n}] {_label(exp)}"
            t0 = time.perf_counter()
            cb = None if progress is None else (lambda f, t, label=label: progress(label, f))
            out[exp.id] = exp.run(cb)
            w = wants(exp.id)
            if w is not None:

                def view(exp: Experiment = exp) -> None:
                    out[("viewer", exp.id)] = _viewer(exp, out)

                out[("figures", exp.id)] = write_experiment(Path(w[0]), exp, out[exp.id], w[1], fork=True,
                                                            meanwhile=view)  # fmt: skip
            if progress is not None:
                progress(f"{label} — {time.perf_counter() - t0:.1f} s", 1.0, done=True)
        for k, (spec, seed) in enumerate(seeds):
            out[("seed", seed)] = _run_seed(spec, seed)
            if progress is not None:
                progress(f"[{len(experiments) + k + 1}/{n}] 4.5 stored seed {seed} re-run", 1.0, done=True)
        return out
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    t0 = time.perf_counter()
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_quiet_on_interrupt, initargs=(os.getpid(),))  # fmt: skip
    try:
        futures: dict[Any, tuple[Any, str, float]] = {}  # future → (key, label, rough cost)
        with stops_held():  # the workers start (here, in submit) with Ctrl-C held till they can end quietly
            for exp in sorted(experiments, key=_cost, reverse=True):
                fut = pool.submit(_run_spec, exp.spec, wants(exp.id))
                futures[fut] = (exp.id, _label(exp), _cost(exp))
            for spec, seed in seeds:
                futures[pool.submit(_run_seed, spec, seed)] = (("seed", seed), f"4.5 stored seed {seed} re-run", 4.0)
        if progress is not None:  # the first run ends only after ≈30 s: say at once what is under way
            progress(f"running {n} runs on {jobs} processes, longest first", None, done=True)
        total = sum(c for _, _, c in futures.values())
        ticking = progress is not None and getattr(progress, "tty", False)  # a terminal: a live line meanwhile
        pending, finished, k = set(futures), 0.0, 0
        while pending:
            ready, pending = wait(pending, timeout=1.0 if ticking else None, return_when=FIRST_COMPLETED)
            for fut in ready:
                key, label, cost = futures[fut]
                if isinstance(key, tuple):
                    out[key] = fut.result()
                else:
                    out[key], figs = fut.result()
                    if figs is not None:
                        out[("figures", key)] = figs
                k, finished = k + 1, finished + cost
                if progress is not None:
                    progress(f"[{k}/{n}] {label} — done at {time.perf_counter() - t0:.1f} s", 1.0, done=True)
            if ticking and pending and progress is not None:  # the share of the weighed work done, the time
                progress(f"{k} of {n} runs done, {len(pending)} running or waiting — "
                         f"{time.perf_counter() - t0:.0f} s", finished / total)  # fmt: skip
    except BaseException:  # a run's error or Ctrl-C: the other runs are not wanted, nor waited for
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return out


def _worker_quiet_on_interrupt(parent: int) -> None:
    """In each worker of :func:`run_experiments`: Ctrl-C (the terminal's SIGINT reaches every process
    of the command) ends the worker at once and silently; the command itself reports the
    interruption, in its one line. The worker starts with SIGINT held (:func:`ndso._interrupts.stops_held`):
    one that came while it was starting ends it here. A SIGINT ignored since the command started
    (inherited) stays ignored. SIGTERM (held too, where the command stops on it) is unblocked at
    its default: the command's stop of its workers, and :func:`_end_with_parent`, end the worker.
    The worker also ends with its command (``parent``, its pid), even one killed outright
    (SIGKILL), rather than live on alone holding the caller's pipes."""
    _end_with_parent(parent)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, lambda *_: os._exit(EXIT_INTERRUPTED))
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def _end_with_parent(parent: int) -> None:
    """Have the kernel send SIGTERM to this process when ``parent`` ends (Linux's
    ``PR_SET_PDEATHSIG``); where it ended already, end now. Elsewhere nothing is set."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the command ended before the request took effect
        os._exit(EXIT_INTERRUPTED)


def _stop_workers(pool) -> None:
    """Terminate the worker processes of ``pool`` (a ``ProcessPoolExecutor``) now, mid-run, and wait
    for them to end (at most 10 s each), so that none still writes into the staging folder once it
    is removed. Before Python 3.14's ``terminate_workers`` there is no public way: its table
    ``_processes`` is used; it is read either way for the wait, which ``terminate_workers`` leaves
    to no one (its ``shutdown(wait=False)`` makes the later ``shutdown(wait=True)`` join nothing)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
    else:
        for proc in procs:
            proc.terminate()
    for proc in procs:
        proc.join(timeout=10)


def summary_entry(exp_id: str, res: SimulationResult, others: dict[str, SimulationResult]) -> dict:
    """The summary.json entry of one experiment: outcome, metrics, claims, wall time."""
    m = res.metrics.to_dict()
    return {
        "title": res.config.get("experiment", {}).get("title", ""),
        "outcome": classify(res).to_dict(),
        "drift_rad": m["drift_rad"],
        "max_position_error_m": m["max_position_error_m"],
        "final_position_error_m": m["final_position_error_m"],
        "max_limit_excess": m["max_limit_excess"],
        "infeasible_steps": m["infeasible_steps"],  # None (null) where the solver has no box
        **{k: m[k] for k in ("collision", "max_jerk") if k in m},  # when collision checking / jerk bounds are on
        "claims": [c.to_dict() for c in judge(exp_id, res, others)],
        "wall_time_s": res.wall_time_s,
    }


def _setup(res: SimulationResult) -> dict:
    cfg = dict(res.config)
    cfg["note"] = (
        "f(θ) of each arm: standard DH chain (rows a, alpha, d, offset) placed by "
        "transform_base_to_world; recompute r_x, r_y, r_z of trajectory.csv from its q columns."
    )
    return cfg


def _write_json(path: Path, data: object) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, allow_nan=True)

    atomic_write(path, write)


def _viewer(exp: Experiment, results: dict) -> str:
    """The report's 3-D viewer of one run (Plotly: imported here only)."""
    from .viewer import viewer_div

    return viewer_div(results[exp.id], exp.task.system, _label(exp), f"view-{exp.id}")


#: share of trajectory.csv's rows written here by :func:`_series_split`, beside result.npz and
#: setup.json; the forked child writes the rest (the two halves of the work then take about as long)
CSV_SHARE_HERE = 0.35


def _series_split(d: Path, res: SimulationResult) -> None:
    """Write trajectory.csv, result.npz and setup.json into ``d`` on two cores: the same files as in order.

    Formatting the CSV's floats is most of the series' time (≈0.18 s of ≈0.25 s for the 4 s
    pentagram). A forked child (:func:`ndso.report.parallel.beside`) writes the last rows into a
    hidden part file while this process writes the first :data:`CSV_SHARE_HERE` of them, then
    result.npz and setup.json; trajectory.csv is then this process's rows and the part, written
    atomically, and the part is removed. Where no child can help, everything runs here, in turn.
    """
    csv_path, part = d / "trajectory.csv", d / ".trajectory.csv.rest"
    cut = int(len(res.series["t"]) * CSV_SHARE_HERE)

    def rest(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            res.write_csv_rows(fh, cut, header=False)  # the header is the first piece's, even where cut is 0

    def first() -> str:
        buf = io.StringIO(newline="")
        res.write_csv_rows(buf, 0, cut, header=True)
        res.save(d / "result.npz")
        _write_json(d / "setup.json", _setup(res))
        return buf.getvalue()

    head = beside(lambda: atomic_write(part, rest), first, (part,))

    def whole(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh, open(part, newline="") as tail:
            fh.write(head)
            shutil.copyfileobj(tail, fh)

    atomic_write(csv_path, whole)
    part.unlink()


def write_experiment(stage: Path, exp: Experiment, res: SimulationResult, fmt: str | None,
                     fork: bool = False, meanwhile: Callable[[], object] | None = None) -> dict[str, str]:  # fmt: skip
    """Write one experiment's folder; returns the figure paths relative to the output folder.

    ``fork``: the figures are drawn in other processes while this one writes the series: by the
    painter where the command started one (:func:`ndso.report.parallel.start_painter`: it has
    imported Matplotlib meanwhile and draws the four figures, two of them in a child of its own),
    else the joint and error figures in a forked child while this process draws the others
    (:func:`ndso.report.parallel.beside`). The same files either way, errors raised here as without
    them. Without figures, ``fork`` splits the series' work instead (:func:`_series_split`).
    ``meanwhile`` (with figures) is called here once the series are written, while the figures are
    drawn elsewhere.
    """
    d = stage / exp.id
    d.mkdir(parents=True, exist_ok=True)

    def series() -> None:
        res.to_csv(d / "trajectory.csv")
        res.save(d / "result.npz")
        _write_json(d / "setup.json", _setup(res))

    if fmt is None:  # `ndso run --no-figures`: the series, setup and summary only
        if fork:
            _series_split(d, res)
        else:
            series()
        return {}
    title = _label(exp)
    files = {k: os.fspath(d / f"{k}.{fmt}") for k in ("3d", "path", "joints", "error")}
    scene = arms_scene(res, exp.task.system)  # the arms' kinematics here: whoever draws needs none
    painting = paint(run_figures, (res, scene, title, exp.id, files), tuple(files.values())) if fork else None
    if painting is not None:
        try:
            series()
            if meanwhile is not None:
                meanwhile()
        except BaseException:
            painting.stop()
            raise
        painting.wait()
    elif fork:

        def series_3d_path() -> None:
            series()
            run_figures_3d_path(res, scene, title, exp.id, files)
            if meanwhile is not None:
                meanwhile()

        plt.figure  # noqa: B018 (Matplotlib imported once, before the fork, for both processes)
        beside(lambda: run_figures_joints_error(res, title, exp.id, files), series_3d_path,
               (files["joints"], files["error"]))  # fmt: skip
    else:
        series()
        run_figures_3d_path(res, scene, title, exp.id, files)
        run_figures_joints_error(res, title, exp.id, files)
        if meanwhile is not None:
            meanwhile()
    figs = dict(files)
    record = getattr(res, "collision", None)  # the per-instant distances of a run with collision checking
    if record is not None:
        from ..collision.figure import figure_distance

        figs["distance"] = save(figure_distance(record, title), os.fspath(d / f"distance.{fmt}"))
    if res.metrics.max_jerk:  # jerk bounds on: the jerk of every bounded arm against its bound
        from .jerk import jerk_figure

        path = d / f"jerk.{fmt}"
        jerk_figure({exp.id: res}, path, arm=next(iter(res.metrics.max_jerk)))
        figs["jerk"] = os.fspath(path)
    if res.metrics.max_limit_excess.max() > EXCESS_TOL:  # a run that breaks a limit shows it first
        figs = {"joints": figs.pop("joints"), **figs}
    return {k: os.path.relpath(v, stage) for k, v in figs.items()}


def reproduce(
    out: str | os.PathLike = "results",
    only: Sequence[str] | None = None,
    fmt: str | None = "png",
    progress: ProgressLine | None = None,
    experiments: Sequence[Experiment] | None = None,
    jobs: int | None = None,
    check_seeds_each: int | None = None,
) -> dict:
    """Run the shipped experiments (or ``only`` those ids) and write everything into ``out``.

    ``fmt`` None: no figures, comparisons, 3-D views nor report (series, tables and summary only).
    ``jobs``: worker processes (default :func:`default_jobs`; 1 runs everything in this process).
    For 4.5 the summary carries ``monte_carlo``, read from the stored 1,000-seed study
    (:mod:`ndso.report.robustness`), of which ``check_seeds_each`` failing and as many passing
    seeds (default :data:`ndso.report.robustness.CHECK_SEEDS`) are re-run and compared.

    Files are produced in a staging folder and moved into place at the end, ``summary.json``
    last: an interrupted run leaves the previous results untouched and no partial summary.
    Returns the summary dictionary.
    """
    from .html import write_report

    if fmt not in ("png", "svg", "pdf", None):
        raise ConfigError(f"unknown figure format {fmt!r}; valid: png, svg, pdf")
    valid = shipped_ids()
    shipped = experiments is None  # the Monte Carlo belongs to the shipped 4.5, not to `ndso run 4.5 --seed N`
    if experiments is None:
        ids = list(only) if only else valid
        unknown = [i for i in ids if i not in valid]
        if unknown:
            raise ConfigError(f"unknown experiment id {unknown[0]!r}; valid ids: {', '.join(valid)}")
        needed = list(dict.fromkeys(ids + [n for i in ids for n in _needs(i) if n not in ids]))
        ids = [i for i in valid if i in ids]
    else:
        ids = [e.id for e in experiments]
    out = Path(out)
    with _folder_for_results(out):
        _check_folder(out, ids)  # before the experiments are built (their build compiles on a first run)
        compile_notice(progress)
        if experiments is None:
            experiments = [load_experiment(i) for i in sorted(needed, key=valid.index)]
        stage = new_stage(out)
        try:
            by_id = {e.id: e for e in experiments}
            study = _load_study() if shipped and "4.5" in ids else None
            n_each = CHECK_SEEDS if check_seeds_each is None else check_seeds_each
            rerun = [(by_id["4.5"].spec, int(r["seed"])) for r in seeds_to_check(study, n_each)] if study else []
            results = run_experiments(
                experiments, progress, default_jobs() if jobs is None else jobs, rerun, (stage, fmt, ids)
            )
            summary: dict = {}
            figures: dict[str, dict[str, str]] = {}
            tables: dict[str, str] = {}
            for i in ids:
                if progress is not None:
                    progress(f"writing {i}", None)
                summary[i] = summary_entry(i, results[i], results)
                figures[i] = results[("figures", i)]
                if i in PAPER_TABLE_OF:
                    md, csv_text = drift_table(i, results[i])
                    (stage / "tables").mkdir(exist_ok=True)
                    name = f"drift_{i}_{PAPER_TABLE_OF[i]}"
                    (stage / "tables" / f"{name}.md").write_text(md, encoding="utf-8")
                    (stage / "tables" / f"{name}.csv").write_text(csv_text, encoding="utf-8")
                    tables[i] = f"tables/{name}.md"
            comp_dir = stage / "comparisons"
            comp_dir.mkdir(exist_ok=True)
            comparisons: dict[str, str] = {}
            if shipped and "4.5" in summary:
                _add_monte_carlo(summary["4.5"], study, by_id["4.5"].spec, results, n_each, comp_dir, fmt, comparisons)
            _add_cycles(summary, results, stage, tables, comp_dir, fmt, comparisons)
            for name, a, b, what, paper in COMPARISONS if fmt else ():
                if a in results and b in results and (a in ids or b in ids):
                    fig = figure_compare(results[a], results[b], a, b, what, paper=paper)
                    save(fig, os.fspath(comp_dir / f"{name}.{fmt}"))
                    comparisons[name] = f"comparisons/{name}.{fmt}"
            if fmt is not None:  # the report, with a 3-D view of each run (Plotly: only here)
                viewers = {i: results[("viewer", i)] if ("viewer", i) in results else _viewer(by_id[i], results)
                           for i in ids}  # fmt: skip
                write_report(stage, summary, figures, tables, comparisons, viewers)
            if not any(comp_dir.iterdir()):
                comp_dir.rmdir()  # no comparison (one run, or no figures): no empty folder
            _write_json(stage / SUMMARY, summary)
            commit(out, stage, _REPLACED)  # all at once: an interruption leaves the previous results whole
            return summary
        finally:
            shutil.rmtree(stage, ignore_errors=True)


def write_failed_run(out: str | os.PathLike, exp_id: str, entry: dict) -> None:
    """The output folder of a run that ended without results (it diverged): its summary only.

    ``entry`` is the run's summary.json entry (its outcome). The folder of an earlier run of
    ``exp_id`` and the earlier report (``_REPLACED``) go, in the same single step as a run's files
    come (:func:`ndso.report.commit.commit`): nothing left there describes another run.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = new_stage(out)
    try:
        _write_json(stage / SUMMARY, {exp_id: entry})
        commit(out, stage, (exp_id, *_REPLACED))
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _load_study() -> list[dict] | None:
    try:
        return load_study()
    except (OSError, ValueError, KeyError):  # a broken install: reported in the summary, never hidden
        return None


def _add_monte_carlo(entry: dict, study, spec: dict, results: dict, n_each: int, comp_dir: Path, fmt: str | None,
                     comparisons: dict) -> None:  # fmt: skip
    """``monte_carlo`` of 4.5 (stored study, re-run seeds compared) and its claims, into ``entry``."""
    if study is None:
        entry["monte_carlo"] = None
        entry["claims"] += [c.to_dict() for c in monte_carlo_claims(None, None)]
        return
    reruns = {k[1]: v for k, v in results.items() if isinstance(k, tuple) and k[0] == "seed"}
    check = check_seeds(study, spec, n_each, reruns)
    mc = monte_carlo(study)
    mc["predictor"] = margin_separation(study) | {
        "name": "stability margin: min over t of min Re eig((I + M^T + dD(t)) M)",
        "rule": "fails when margin < threshold",
    }  # fmt: skip
    mc["check"] = check
    mc["source"] = "ndso/data/robustness_4.5.csv"
    mc["command"] = f"ndso sweep {MONTE_CARLO_OF['4.5']}"
    entry["monte_carlo"] = mc
    entry["claims"] += [c.to_dict() for c in monte_carlo_claims(mc, check)]
    if fmt is None:
        return
    save(figure_margin(study), os.fspath(comp_dir / f"monte_carlo_4.5.{fmt}"))
    comparisons["monte_carlo_4.5"] = f"comparisons/monte_carlo_4.5.{fmt}"


def _add_cycles(summary: dict, results: dict, stage: Path, tables: dict, comp_dir: Path, fmt: str | None,
                comparisons: dict) -> None:  # fmt: skip
    """Drift per cycle of the experiments that repeat their path: into the summary, a table, a figure."""
    drifts = {}
    for i, entry in summary.items():
        cyc = cycles_of(results[i].config.get("experiment", {}))
        if cyc is not None:
            drifts[i] = cycle_drift(results[i], *cyc)
            entry["cycles"] = dict(drifts[i])
    if not drifts:
        return
    md, csv_text = cycle_table(drifts)
    (stage / "tables").mkdir(exist_ok=True)
    (stage / "tables" / "drift_per_cycle.md").write_text(md, encoding="utf-8")
    (stage / "tables" / "drift_per_cycle.csv").write_text(csv_text, encoding="utf-8")
    tables[next(iter(drifts))] = "tables/drift_per_cycle.md"
    if fmt is None:
        return
    save(figure_cycles(drifts), os.fspath(comp_dir / f"drift_per_cycle.{fmt}"))
    comparisons["drift_per_cycle"] = f"comparisons/drift_per_cycle.{fmt}"


def _needs(exp_id: str) -> tuple[str, ...]:
    from .claims import CLAIMS

    return CLAIMS.get(exp_id, ((), None))[0]
