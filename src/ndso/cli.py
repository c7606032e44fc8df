"""The ``ndso`` command line: reproduce the paper, run your own experiment files, animate."""

from __future__ import annotations

import argparse
import gc
import os
import sys
from pathlib import Path

from . import __version__
from .exceptions import ConfigError, NDSOError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ndso", description=("Drift-free, limit-respecting motion planning of redundant arms (the NDSO scheme).")
    )
    p.add_argument("--version", action="version", version=f"ndso {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("reproduce", help="run the paper's experiments; write figures, tables and a report")
    r.add_argument("--out", default="results", help="output folder (default: results/)")
    r.add_argument("--only", nargs="+", metavar="ID", help="run only these experiment ids")
    r.add_argument("--format", default="png", choices=("png", "svg", "pdf"), help="figure format")
    r.add_argument("--quiet", action="store_true", help="no progress display")

    run = sub.add_parser("run", help="run your own experiment file (same format as the shipped ones)")
    run.add_argument("file", help="experiment file (YAML), or a shipped experiment id")
    run.add_argument("--out", default=None,
                     help="output folder: summary.json and report.html, the run itself in OUT/<id>/ "
                          "(default: runs/<id>, so the run is in runs/<id>/<id>/)")
    run.add_argument("--format", default="png", choices=("png", "svg", "pdf"), help="figure format")
    run.add_argument("--no-figures", action="store_true",
                     help="write the series, setup and summary only: no figures, report nor 3-D view (faster)")
    run.add_argument("--quiet", action="store_true", help="no progress display")
    run.add_argument("--seed", type=int, default=None, help="seed of the perturbed network (replays a sweep's run)")
    run.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="override a sweep parameter (alpha, beta, rho_p, rho_v, lambda_v, lambda_p, gamma, "
                          "solver, path_scale, duration); repeatable")  # fmt: skip

    sub.add_parser("experiments", help="list the shipped experiments",
                   description="List the shipped experiment ids (for `ndso run ID`), their titles and the paper's "
                               "section.")  # fmt: skip

    sw = sub.add_parser("sweep", help="parameter sweeps and Monte Carlo runs on Dask (resumable)")
    sw.add_argument("spec", nargs="?", help="sweep file (YAML)")
    sw.add_argument("--out", default=None, help="output folder (default: results/sweeps/<name>)")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    sw.add_argument("--workers", type=int, default=None, help="local cluster size (default 2)")
    sw.add_argument("--report", default=None, metavar="DIR", help="redraw the summary and figures from stored rows")
    sw.add_argument("--count", type=int, default=None, metavar="N",
                    help="run only the first N runs of the sweep (the same folder later takes the rest)")
    sw.add_argument("--quiet", action="store_true", help="no progress display")

    a = sub.add_parser("animate", help="animate a stored run: the arms drawing their paths (nothing re-simulated)")
    a.add_argument("run_dir", metavar="RUN_DIR",
                   help="a run folder written by `ndso run` or `ndso reproduce` (result.npz, setup.json)")
    a.add_argument("--out", default=None, help="output .gif (or .mp4 with ffmpeg); default RUN_DIR/animation.gif")
    a.add_argument("--quiet", action="store_true", help="no progress display")

    v = sub.add_parser("view", help="an interactive 3-D view (one HTML file) of a stored run")
    v.add_argument("run_dir", metavar="RUN_DIR",
                   help="a run folder written by `ndso run` or `ndso reproduce` (result.npz, setup.json)")
    v.add_argument("--out", default=None, help="output HTML file; default RUN_DIR/view.html")
    return p


def _numba_fast_start() -> None:
    """Before a command's first Numba kernel: SciPy's BLAS for Numba without all of scipy.linalg
    (:func:`ndso._lazy.numba_blas_alone`, about 0.2 s less per process)."""
    from ._lazy import numba_blas_alone

    numba_blas_alone()


def _cmd_reproduce(args) -> int:
    from .report.reproduce import ProgressLine, reproduce

    _numba_fast_start()
    line = ProgressLine(quiet=args.quiet)
    summary = reproduce(args.out, args.only, args.format, line)  # it says it compiles before it builds
    line.close()
    n = sum(c["holds"] is not None for s in summary.values() for c in s["claims"])
    held = sum(c["holds"] is True for s in summary.values() for c in s["claims"])
    outcomes = ", ".join(f"{i} {s['outcome']['class']}" for i, s in summary.items())
    print(f"{held}/{n} claims hold; outcomes: {outcomes}; wrote {os.path.join(args.out, 'summary.json')} "
          "and report.html")  # fmt: skip
    older = sorted(d.name for d in Path(args.out).iterdir() if (d / "result.npz").is_file() and d.name not in summary)
    if older:  # --only into a folder of a whole run: what the new summary and report do not cover
        print(f"ndso: note: summary.json and report.html cover {', '.join(summary)} only; {len(older)} other "
              f"run folder(s) in {args.out} are from an earlier run: {', '.join(older)}", file=sys.stderr)
    return 0  # every experiment ran; set 2 and the pseudo-inverse break limits by design


def _run_line(exp_id: str, oc: dict, drift: float | None, out: str, drift_unit: str = "rad") -> str:
    """The one-line summary of ``ndso run``: :meth:`ndso.outcome.Outcome.describe` of the outcome
    (as written into summary.json), the largest |drift| [``drift_unit``] and where the files went."""
    from .outcome import Outcome

    lv, rel = oc.get("worst_limit_excess"), oc.get("max_relative_position_error_m")
    text = Outcome(
        oc["class"], tuple(oc.get("flags", ())), oc.get("max_position_error_m"),
        None if lv is None else (lv["level"], lv["arm"], lv["value"]), oc.get("infeasible_steps"),
        oc.get("limits_active_steps"), oc.get("message", ""),
        max_orientation_error_rad=oc.get("max_orientation_error_rad"),
        max_relative_pose_error=None if rel is None else (rel, oc["max_relative_orientation_error_rad"]),
        min_distance=None if oc.get("min_distance_m") is None else (
            oc["min_distance_m"], oc["distance_floor_m"], oc["closest_pair"]),
    ).describe()  # fmt: skip
    if oc["class"] not in ("diverged", "error"):  # the class, then what decided it
        name, _, rest = text.partition(", ")
        text = f"{name} — {rest}"
    return f"{exp_id}: {text}" + ("" if drift is None else f", max |drift| {drift:.3e} {drift_unit}") + f"; wrote {out}"


def _experiment_spec(id_or_file: str) -> dict:
    """The validated document of a shipped experiment id or a file, not yet built (``--set`` and
    ``--seed`` change it first: the experiment is built once)."""
    from .config import load_yaml, shipped_ids, shipped_path, validate_experiment

    path = id_or_file
    if not (os.path.sep in path or path.endswith((".yaml", ".yml")) or os.path.exists(path)):
        path = shipped_path(path)
    if not os.path.exists(path):
        raise ConfigError(f"no experiment file {path!r}; shipped ids: {', '.join(shipped_ids())}")
    return validate_experiment(load_yaml(path))


def _warm_painter() -> None:
    """The painter's imports (:func:`ndso.report.parallel.start_painter`): Matplotlib and the figures."""
    from .report import figures

    figures.plt.figure  # noqa: B018 (Matplotlib's import)


def _cmd_run(args) -> int:
    from .report import parallel

    if not args.no_figures:  # Matplotlib imported in a forked painter while this process imports Numba and runs
        parallel.start_painter(_warm_painter)
    try:
        return _run(args)
    finally:
        parallel.stop_painter()  # one given no job (an error before the figures): stopped at once


def _run(args) -> int:
    from .config import build_experiment
    from .exceptions import IntegrationError
    from .outcome import EXIT_CODES, from_exception
    from .report.reproduce import ProgressLine, compile_notice, reproduce, write_failed_run
    from .robot import PRISMATIC

    _numba_fast_start()
    line = ProgressLine(quiet=args.quiet)
    spec = _experiment_spec(args.file)  # its id is a checked file name (one path component) from here on
    suffix = ""
    if args.seed is not None or args.set:
        from ._validate import file_name
        from .sweep import apply_params, parse_override
        from .sweep.spec import check_overrides

        if args.seed is not None and args.seed < 0:
            raise ConfigError(f"--seed must be >= 0, got {args.seed}")
        params = dict(parse_override(s) for s in args.set)
        check_overrides(spec, params, args.seed)
        spec = apply_params(spec, params, args.seed)
        suffix = "".join(f"-{k}{v:g}" if isinstance(v, float) else f"-{k}{v}" for k, v in params.items())
        suffix += "" if args.seed is None else f"-seed{args.seed}"
        if args.out is None:
            file_name("the output folder's name (id and --set values)", spec["id"] + suffix)
    compile_notice(line)  # before the experiment's build, which compiles its first kernels
    exp = build_experiment(spec)
    out = args.out or os.path.join(RUN_FOLDER, exp.id + suffix)  # not results/<id>: reproduce's run folder
    try:  # a diverged run leaves its summary only (reproduce removes a folder it made for nothing)
        fmt = None if args.no_figures else args.format
        summary = reproduce(out, fmt=fmt, progress=line, experiments=[exp])
    except IntegrationError as exc:
        oc = from_exception(exc).to_dict()
        write_failed_run(out, exp.id, {"title": exp.spec.get("title", ""), "outcome": oc})
        line.close()
        print(_run_line(exp.id, oc, None, out))
        return EXIT_CODES[oc["class"]]
    m = summary[exp.id]
    drift = max(abs(v) for arm in m["drift_rad"].values() for v in arm)
    line.close()  # the summary starts a line of its own, also after a progress line left open on a terminal
    slides = any((arm.joints.kind == PRISMATIC).any() for arm in exp.task.system.arms)
    unit = "rad (m for sliding joints)" if slides else "rad"
    print(_run_line(exp.id, m["outcome"], drift, os.path.join(out, exp.id), unit))  # the run folder, for `ndso view`
    return EXIT_CODES[m["outcome"]["class"]]


def _cmd_experiments(args) -> int:
    from .config import load_experiment, shipped_ids

    ids = shipped_ids()
    width = max(map(len, ids))
    for i in ids:
        spec = load_experiment(i).spec
        print(f"{i:{width}s}  {spec.get('title', '')} [{spec.get('paper', '')}]")
    return 0


def _cmd_sweep(args) -> int:
    from .report.reproduce import ProgressLine, compile_notice
    from .sweep import SweepInterrupted, load_sweep, run_sweep, write_sweep_report

    if args.report:
        if args.spec:
            raise ConfigError("give either a sweep file or --report DIR, not both")
        written = write_sweep_report(args.report)
        print((Path(args.report) / "summary.md").read_text(encoding="utf-8"), end="")
        print(f"wrote {', '.join(written.values())} in {args.report}")
        return 0
    if not args.spec:
        raise ConfigError("give a sweep file (or --report DIR to redraw stored results)")
    spec = load_sweep(args.spec)
    out = args.out or os.path.join("results", "sweeps", spec.name)
    line = ProgressLine(quiet=args.quiet)
    if args.scheduler is None:  # the local cluster's workers compile into this installation's cache
        compile_notice(line)

    def progress(done: int, total: int, row: dict) -> None:
        line(f"sweep {spec.name}: {done}/{total} runs", done / total, done=done == total)

    try:
        stats = run_sweep(spec, out, args.scheduler, args.workers, progress, count=args.count)
    except SweepInterrupted:
        _summarise_stopped_sweep(out)
        raise
    write_sweep_report(out)
    print((Path(out) / "summary.md").read_text(encoding="utf-8"), end="")
    not_run = stats["sweep_runs"] - stats["stored"]
    partial = ""
    if not_run > 0:  # --count: a partial sweep must not read as a complete one
        why = f" (--count {args.count})" if args.count is not None else ""
        partial = (f"; {stats['stored']} of the sweep's {stats['sweep_runs']} runs are stored, {not_run} not "
                   f"run{why}: the same command without --count runs them")  # fmt: skip
    print(f"{stats['computed']} runs computed now, {stats['already_done']} were already stored, "
          f"{stats['failed']} of those computed now did not succeed ({stats['errors']} raised){partial}; "
          f"rows in {os.path.join(out, 'rows.sqlite')}")  # fmt: skip
    return 0  # the sweep ran; its summary counts the outcomes


def _summarise_stopped_sweep(out: str) -> None:
    """After a Ctrl-C, rewrite the sweep's summary and figures from the rows ``out`` holds now.

    The summary is written only by a sweep that ends: without this, the one of an earlier
    invocation would stay, counting fewer rows. It says "N of M runs" as any partial sweep's
    (:func:`ndso.sweep.report.summarise`). Nothing to do where the sweep stopped before its first
    row (no rows.sqlite: the folder was not kept). A second Ctrl-C, or any error meanwhile (a
    file that cannot be written), leaves no summary and no figure rather than stale ones, and the
    command still ends as stopped; the rows stay, and ``ndso sweep --report`` writes them.
    """
    from .sweep import write_sweep_report
    from .sweep.report import REPORT_FIGURES

    folder = Path(out)
    if not (folder / "rows.sqlite").exists():
        return
    try:
        write_sweep_report(folder)
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - the stop is what to report; the report is redone on demand
        for name in ("summary.md", "summary.csv", *(f"{f}.png" for f in REPORT_FIGURES)):
            (folder / name).unlink(missing_ok=True)


def _cmd_animate(args) -> int:
    from .report.animate import animate, writable_file
    from .report.reproduce import ProgressLine, run_label
    from .report.viewer import load_run

    _numba_fast_start()
    if args.out:
        if os.path.splitext(args.out)[1].lower() not in (".gif", ".mp4"):
            raise ConfigError(f"animation file must end in .gif or .mp4, got {args.out!r}")
        writable_file(args.out)  # at once: a missing or read-only folder is said before anything else
    run_dir = _run_folder(args.run_dir, "animate")
    out = args.out or os.path.join(run_dir, "animation.gif")
    writable_file(out)
    res, system, setup = load_run(run_dir)
    exp = setup.get("experiment", {})
    line = ProgressLine(quiet=args.quiet)
    animate(res, system, out, run_label(exp.get("id", ""), exp.get("title", "")),
            progress=lambda i, n: line(f"animating {run_dir}: frame {i + 1}/{n}", (i + 1) / n, done=i + 1 == n))
    print(f"wrote {out}")
    return 0


def _run_folder(path: str, command: str) -> str:
    """The run folder that RUN_DIR names: itself, or the one run of an output folder of `ndso run`
    (``OUT/summary.json`` with one experiment, its run in ``OUT/<id>``); anything else is refused."""
    if os.path.isfile(os.path.join(path, "result.npz")):
        return path
    summary = os.path.join(path, "summary.json")
    if os.path.isfile(summary):
        import json

        try:
            with open(summary, encoding="utf-8") as fh:
                ids = [i for i in json.load(fh) if os.path.isfile(os.path.join(path, str(i), "result.npz"))]
        except (OSError, ValueError, TypeError):
            ids = []
        if len(ids) == 1:
            return os.path.join(path, str(ids[0]))
        if ids:
            raise ConfigError(f"{path} holds {len(ids)} runs; name one: "
                              + ", ".join(os.path.join(path, str(i)) for i in ids))  # fmt: skip
    raise _not_a_run(path, command)


def _not_a_run(path: str, command: str) -> ConfigError:
    """The refusal of a RUN_DIR that is not a run folder; for an experiment id or file, how to make one."""
    from .config import load_experiment

    try:
        exp = load_experiment(path)
    except NDSOError:
        exp = None
    if not os.path.exists(path) and exp is None:
        return ConfigError(f"{path} does not exist: give a run folder written by `ndso run` (result.npz, setup.json)")
    if exp is None or os.path.isdir(path):
        return ConfigError(f"{path} is not a run folder: it needs result.npz and setup.json (written by `ndso run`)")
    return ConfigError(f"{path} is an experiment, not a stored run: `ndso run {path} --out DIR` first, "
                       f"then `ndso {command} DIR/{exp.id}`")  # fmt: skip


def _cmd_view(args) -> int:
    from .report.viewer import view_run

    _numba_fast_start()
    written = view_run(_run_folder(args.run_dir, "view"), args.out)
    print(f"wrote {written}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run one command; every failure is one line on stderr and an exit code (see ``ndso.outcome``)."""
    commit = sys.modules.get("ndso.report.commit")
    if commit is not None:  # an earlier command of this process (a test, a notebook) wrote those
        commit.COMMITTED.clear()
    try:
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM before a command started (while parsing, importing)
        from ._interrupts import was_terminated

        print(f"\nndso: {'terminated (SIGTERM)' if was_terminated() else 'interrupted'}; nothing was written",
              file=sys.stderr)  # fmt: skip
        return 143 if was_terminated() else 130


def console_main() -> int:
    """The ``ndso`` command and ``python -m ndso``: :func:`main` on ``sys.argv``, then a short exit.

    Numba's typing registries, set up in any process that runs a kernel, leave about a million
    Python objects behind, and the interpreter's last garbage collection at exit walks them all:
    ≈0.15 s on a 2-core machine, twice the default run's simulation. They are frozen here
    (:func:`gc.freeze`) once the command is done, so that last search for reference cycles skips
    them: the atexit handlers, the joining of threads and the release of every object that is not
    in a cycle happen as before; the memory of the cycles goes back to the operating system with
    the process. ndso closes its files itself (each written atomically), so none waits on it.

    SIGTERM stops the command as Ctrl-C does (:func:`ndso._interrupts.stop_on_sigterm`): its
    worker processes stopped, nothing partial left, one line, exit 143.
    """
    import signal

    from ._interrupts import stop_on_sigterm

    stop_on_sigterm()
    try:
        code = main()
    finally:  # the command has said how it ended: a SIGTERM during the exit just ends the process
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    gc.freeze()
    return code


def _os_error_line(exc: OSError) -> str:
    reason = exc.strerror or (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    where = f": {os.fspath(exc.filename)!r}" if exc.filename is not None else ""
    return f"ndso: error: {reason}{where}"


class _NeverRaised(Exception):
    """Stands for :class:`ndso.sweep.runner.SweepInterrupted` while the runner is not imported."""


def _sweep_interrupted() -> type[BaseException]:
    """The sweep runner's interruption, without importing the runner (and everything it builds on)
    for a command that never ran a sweep: only a loaded runner can have raised it."""
    runner = sys.modules.get("ndso.sweep.runner")
    return _NeverRaised if runner is None else runner.SweepInterrupted


#: where ``ndso run`` writes without ``--out`` (``runs/<id>/``), apart from ``ndso reproduce``'s ``results/``
RUN_FOLDER = "runs"

#: exit status after the reader of stdout went away: 128 + SIGPIPE, as a shell reports a command it killed
EXIT_BROKEN_PIPE = 141


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    handler = {
        "reproduce": _cmd_reproduce,
        "run": _cmd_run,
        "experiments": _cmd_experiments,
        "animate": _cmd_animate,
        "sweep": _cmd_sweep,
        "view": _cmd_view,
    }[args.command]
    from ._interrupts import was_terminated
    from .exceptions import IntegrationError
    from .outcome import EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_ERROR, EXIT_INTERRUPTED, EXIT_TERMINATED

    try:
        return handler(args)
    except IntegrationError as exc:
        print(f"ndso: diverged: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return EXIT_DIVERGED
    except NDSOError as exc:
        print(f"ndso: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _sweep_interrupted() as exc:  # evaluated only when an exception gets here
        print(f"\nndso: {exc}", file=sys.stderr)
        return EXIT_TERMINATED if was_terminated() else EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader of stdout left (`| head`): stop, as a command killed by SIGPIPE
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout at exit
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # a file or folder that cannot be read or written: bad input, one line
        print(_os_error_line(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (:func:`ndso._interrupts.stop_on_sigterm`)
        what = "terminated (SIGTERM)" if was_terminated() else "interrupted"
        commit = sys.modules.get("ndso.report.commit")  # loaded only by a command that writes results
        done = list(commit.COMMITTED) if commit is not None else []
        if done:  # the stop came after the results were in place, as they were meant to be
            print(f"\nndso: {what} after the results were written, whole, to {os.fspath(done[-1])}",
                  file=sys.stderr)  # fmt: skip
        else:
            print(f"\nndso: {what}; nothing partial was written (previous results are untouched)", file=sys.stderr)
        return EXIT_TERMINATED if was_terminated() else EXIT_INTERRUPTED
    except Exception as exc:  # one line, not a traceback; NDSO_DEBUG=1 shows it
        if os.environ.get("NDSO_DEBUG"):
            raise
        text = str(exc).splitlines()[0] if str(exc) else ""
        print(f"ndso: internal error: {type(exc).__name__}: {text} (NDSO_DEBUG=1 shows the traceback)",
              file=sys.stderr)  # fmt: skip
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
