"""Whole-process wall and CPU time of ``ndso run`` and ``ndso --help``: medians of several runs, warm cache.

Run:  python benchmarks/bench_startup.py [--repeat 5] [--experiment 4.1-set4] [--baseline /work/main/src]
                                         [--bytecode] [--phases]

Each command is started as a new Python process (``python -m ndso ...``) with this tree's
``src`` first on ``PYTHONPATH``; with ``--baseline SRC`` the same commands are also run from
that tree, interleaved (baseline, this, baseline, this, ...) so both see the same machine load,
and the ratios are printed. One warm-up run of each variant fills the Numba caches first (not
timed). The CPU time (user + system of the child process) is printed next to the wall time:
on a shared, loaded machine it moves much less than the wall time. Not part of the test suite.

``--bytecode``: Python may cache compiled bytecode (``PYTHONDONTWRITEBYTECODE`` unset, the cache
in a temporary ``PYTHONPYCACHEPREFIX``), as for an installed package; without it, an environment
that sets ``PYTHONDONTWRITEBYTECODE=1`` recompiles ndso's modules from source in every process.
``--phases``: where the time of one ``ndso run --no-figures`` and of its figures goes, phase by
phase in one process of this tree (medians of ``--repeat`` processes): the floor that no change
to ndso's own code removes (NumPy, Numba, Numba's one-time registry set-up, the cached kernels'
loads, the simulation) and the rest. The figures are timed one after another here; ``ndso run``
draws the joint and error figures in a forked child process while it writes the series and draws
the others (``ndso.report.parallel``), so with two free cores its wall time is less than the sum.
With a core free when it starts, ``ndso run`` (with figures) forks a painter first, which imports
Matplotlib while the command imports Numba and runs, then draws the four figures (two of them in a
child of its own) while the command writes the series: "matplotlib import" is then off the
command's path, and the figures' CPU time is shared by two cores with the series'.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "src"))


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


#: environment of the timed processes (``--bytecode`` adds a bytecode cache)
ENV: dict[str, str] = {}

#: one process, phase by phase: (label, statement), timed in order; ``--phases`` prints their medians
PHASES = (
    ("numpy import", "import numpy"),
    ("SciPy's BLAS alone, for Numba (as the command line does first)",
     "from ndso._lazy import numba_blas_alone; numba_blas_alone()"),
    ("numba import", "import numba"),
    ("ndso modules (config, simulation, report)", "import ndso.config, ndso.simulation, ndso.report.reproduce"),
    ("numba registry set-up (once per process)",
     "from numba.core.registry import cpu_target; cpu_target.target_context.refresh()"),
    ("build the experiment", "from ndso.cli import _experiment_spec; from ndso.config import build_experiment; "
                             "exp = build_experiment(_experiment_spec(EXP))"),
    ("run: cached kernels' loads + simulation", "res = exp.run()"),
    ("run again: simulation alone", "exp.run()"),
    ("trajectory.csv", "res.to_csv(os.path.join(OUT, 't.csv'))"),
    ("result.npz", "res.save(os.path.join(OUT, 'r.npz'))"),
    ("summary entry (metrics, claims)", "from ndso.report.reproduce import summary_entry; "
                                        "summary_entry(EXP, res, {EXP: res})"),
    ("the painter's job: arms' scene worked out, result and scene pickled",
     "import pickle; from ndso.report.figures import arms_scene; "
     "job = pickle.dumps((res, arms_scene(res, exp.task.system)), protocol=pickle.HIGHEST_PROTOCOL)"),
    ("matplotlib import", "from ndso.report import figures as F; F.plt.figure"),
    ("figures: 3d, path, joints, error (drawn, saved)",
     "[F.save(f, os.path.join(OUT, f'{k}.png')) for k, f in (('3d', F.figure_3d(res, exp.task.system, EXP)), "
     "('path', F.figure_path(res, EXP, EXP)), ('joints', F.figure_joints(res, EXP, EXP)), "
     "('error', F.figure_error(res, EXP, EXP)))]"),
    ("3-D viewer (plotly.js figure)", "from ndso.report.viewer import viewer_div; "
                                      "viewer_div(res, exp.task.system, EXP, 'v')"),
)  # fmt: skip


def _phases(src: str, experiment: str, repeat: int) -> None:
    """Print the median wall and CPU time of each of :data:`PHASES` over ``repeat`` processes."""
    lines = ["import os, sys, tempfile, time, json", f"EXP = {experiment!r}", "OUT = tempfile.mkdtemp()", "t = []"]
    for _, stmt in PHASES:
        lines += ["w, c = time.perf_counter(), time.process_time()", stmt,
                  "t.append((time.perf_counter() - w, time.process_time() - c))"]  # fmt: skip
    lines.append("print(json.dumps(t))")
    code = "\n".join(lines)
    env = dict(os.environ, **ENV, PYTHONPATH=src)
    runs = []
    for k in range(repeat + 1):  # the first fills the caches, untimed
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"phases failed: {proc.stderr.strip()}")
        if k:
            runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    print(f"\nphases of one process ({experiment}), median of {repeat}: wall | CPU [s]")
    print("| phase | wall | CPU |")
    print("|---|---|---|")
    for i, (label, _) in enumerate(PHASES):
        w = statistics.median(r[i][0] for r in runs)
        c = statistics.median(r[i][1] for r in runs)
        print(f"| {label} | {w:.3f} | {c:.3f} |")


def _wall(src: str, argv: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``python -m ndso ARGV`` process run from ``src``."""
    env = dict(os.environ, **ENV, PYTHONPATH=src)
    c0, t0 = _cpu(), time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ndso", *argv], env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    if proc.returncode not in (0, 3):  # 3: a run that finished outside the limits still ran
        raise SystemExit(f"{' '.join(argv)} from {src} failed ({proc.returncode}): {proc.stderr.strip()}")
    return wall, cpu


def _cell(xs: list[tuple[float, float]]) -> str:
    wall, cpu = [x[0] for x in xs], [x[1] for x in xs]
    return f"{statistics.median(wall):.2f} ({min(wall):.2f}–{max(wall):.2f}) | {statistics.median(cpu):.2f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--experiment", default="4.1-set4")
    ap.add_argument("--baseline", default=None, metavar="SRC", help="another tree's src/ to compare against")
    ap.add_argument("--bytecode", action="store_true", help="let Python cache bytecode, as for an installed package")
    ap.add_argument("--phases", action="store_true", help="also time the phases of one run of this tree")
    args = ap.parse_args()
    pycache = tempfile.mkdtemp(prefix="ndso-pycache-") if args.bytecode else None
    if pycache is not None:
        ENV.update(PYTHONDONTWRITEBYTECODE="", PYTHONPYCACHEPREFIX=pycache)
    variants = {"this": HERE} | ({"baseline": os.path.abspath(args.baseline)} if args.baseline else {})
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "run")
        commands = {
            "ndso --help": ["--help"],
            f"ndso run {args.experiment}": ["run", args.experiment, "--out", out, "--quiet"],
            f"ndso run {args.experiment} --no-figures": ["run", args.experiment, "--out", out, "--quiet",
                                                         "--no-figures"],
        }  # fmt: skip
        times: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for name, argv in commands.items():
            for src in variants.values():
                _wall(src, argv)  # warm-up: Numba caches, file-system caches
            for _ in range(args.repeat):
                for v, src in sorted(variants.items()):  # baseline first, then this tree: interleaved
                    times.setdefault((name, v), []).append(_wall(src, argv))
        floor = []  # the interpreter alone (site, .pth files): what no change to ndso can go below
        for _ in range(args.repeat):
            c0, t0 = _cpu(), time.perf_counter()
            subprocess.run([sys.executable, "-c", "pass"], check=True, env=dict(os.environ, **ENV))
            floor.append((time.perf_counter() - t0, _cpu() - c0))
    print(f"whole-process time [s], median of {args.repeat} (wall min–max), warm cache, {os.cpu_count()} cores")
    extra = " baseline: wall | CPU | ratio wall | ratio CPU |" if args.baseline else ""
    print("| command | this tree: wall | CPU |" + extra)
    print("|---|---|---|" + ("---|---|---|---|" if args.baseline else ""))
    for name in commands:
        t = times[(name, "this")]
        row = f"| `{name}` | {_cell(t)} |"
        if args.baseline:
            b = times[(name, "baseline")]
            rw = statistics.median(x[0] for x in b) / statistics.median(x[0] for x in t)
            rc = statistics.median(x[1] for x in b) / statistics.median(x[1] for x in t)
            row += f" {_cell(b)} | {rw:.2f}× | {rc:.2f}× |"
        print(row)
    print(f"| `python -c pass` (the interpreter's own start) | {_cell(floor)} |")
    if args.bytecode:
        print("(bytecode cached, as for an installed package)")
    if args.phases:
        _phases(HERE, args.experiment, args.repeat)


if __name__ == "__main__":
    main()
