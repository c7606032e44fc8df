"""The ``ndso`` command line: reproduce the paper, run your own experiment files, animate."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import __version__
from .exceptions import NDSOError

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
    run.add_argument("--out", default=None, help="output folder (default: results/<id>)")
    run.add_argument("--format", default="png", choices=("png", "svg", "pdf"))
    run.add_argument("--quiet", action="store_true")

    sub.add_parser("experiments", help="list the shipped experiments")

    sw = sub.add_parser("sweep", help="parameter sweeps and Monte Carlo runs on Dask (resumable)")
    sw.add_argument("spec", nargs="?", help="sweep file (YAML)")
    sw.add_argument("--out", default=None, help="output folder (default: results/sweeps/<name>)")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    sw.add_argument("--workers", type=int, default=None, help="local cluster size (default 2)")
    sw.add_argument("--report", default=None, metavar="DIR", help="redraw the summary and figures from stored rows")
    sw.add_argument("--quiet", action="store_true")

    a = sub.add_parser("animate", help="animate both arms drawing their paths")
    a.add_argument("experiment", help="a shipped experiment id or an experiment file")
    a.add_argument("--out", default=None, help="output .gif (or .mp4 with ffmpeg); default <id>.gif")
    a.add_argument("--quiet", action="store_true")
    return p


def _cmd_reproduce(args) -> int:
    from .report.reproduce import ProgressLine, reproduce

    summary = reproduce(args.out, args.only, args.format, ProgressLine(quiet=args.quiet))
    n = sum(len(s["claims"]) for s in summary.values())
    held = sum(c["holds"] for s in summary.values() for c in s["claims"])
    print(f"{held}/{n} claims hold; wrote {os.path.join(args.out, 'summary.json')} and report.html")
    return 0


def _cmd_run(args) -> int:
    from .config import load_experiment
    from .report.reproduce import ProgressLine, reproduce

    exp = load_experiment(args.file)
    out = args.out or os.path.join("results", exp.id)
    summary = reproduce(out, fmt=args.format, progress=ProgressLine(quiet=args.quiet), experiments=[exp])
    m = summary[exp.id]
    drift = max(abs(v) for arm in m["drift_rad"].values() for v in arm)
    print(
        f"{exp.id}: max |drift| {drift:.3e} rad, max error {max(m['max_position_error_m'].values()):.3e} m, "
        f"infeasible instants {m['infeasible_steps']}; wrote {out}"
    )
    return 0


def _cmd_experiments(args) -> int:
    from .config import load_experiment, shipped_ids

    for i in shipped_ids():
        spec = load_experiment(i).spec
        print(f"{i:10s} {spec.get('title', '')} [{spec.get('paper', '')}]")
    return 0


def _cmd_sweep(args) -> int:
    from .exceptions import ConfigError
    from .report.reproduce import ProgressLine
    from .sweep import load_sweep, run_sweep, write_sweep_report

    if args.report:
        if args.spec:
            raise ConfigError("give either a sweep file or --report DIR, not both")
        out = write_sweep_report(args.report)
        print((Path(args.report) / "summary.md").read_text(encoding="utf-8"), end="")
        print(f"wrote {', '.join(out.values())} in {args.report}")
        return 0
    if not args.spec:
        raise ConfigError("give a sweep file (or --report DIR to redraw stored results)")
    spec = load_sweep(args.spec)
    out = args.out or os.path.join("results", "sweeps", spec.name)
    line = ProgressLine(quiet=args.quiet)

    def progress(done: int, total: int, row: dict) -> None:
        line(f"sweep {spec.name}: {done}/{total} runs", done / total, done=done == total)

    stats = run_sweep(spec, out, args.scheduler, args.workers, progress)
    write_sweep_report(out)
    print((Path(out) / "summary.md").read_text(encoding="utf-8"), end="")
    print(f"{stats['computed']} runs computed now, {stats['already_done']} were already stored, "
          f"{stats['errors']} failed; rows in {os.path.join(out, 'rows.sqlite')}")  # fmt: skip
    return 0


def _cmd_animate(args) -> int:
    from .config import load_experiment
    from .exceptions import ConfigError
    from .report.animate import animate
    from .report.reproduce import ProgressLine

    exp = load_experiment(args.experiment)
    out = args.out or f"{exp.id}.gif"
    if os.path.splitext(out)[1].lower() not in (".gif", ".mp4"):
        raise ConfigError(f"animation file must end in .gif or .mp4, got {out!r}")
    progress = ProgressLine(quiet=args.quiet)
    res = exp.run(lambda f, t: progress(f"simulating {exp.id}", f))
    progress(f"simulating {exp.id}", 1.0, done=True)
    animate(exp, res, out)
    print(f"wrote {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handler = {
        "reproduce": _cmd_reproduce,
        "run": _cmd_run,
        "experiments": _cmd_experiments,
        "animate": _cmd_animate,
        "sweep": _cmd_sweep,
    }[args.command]
    try:
        return handler(args)
    except NDSOError as exc:
        print(f"ndso: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nndso: interrupted; nothing partial was written (previous results are untouched)", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
