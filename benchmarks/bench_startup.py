"""Whole-process wall and CPU time of ``ndso run`` and ``ndso --help``: medians of several runs, warm cache.

Run:  python benchmarks/bench_startup.py [--repeat 5] [--experiment 4.1-set4] [--baseline /work/main/src]

Each command is started as a new Python process (``python -m ndso ...``) with this tree's
``src`` first on ``PYTHONPATH``; with ``--baseline SRC`` the same commands are also run from
that tree, interleaved (baseline, this, baseline, this, ...) so both see the same machine load,
and the ratios are printed. One warm-up run of each variant fills the Numba caches first (not
timed). The CPU time (user + system of the child process) is printed next to the wall time:
on a shared, loaded machine it moves much less than the wall time. Not part of the test suite.
"""

from __future__ import annotations

import argparse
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


def _wall(src: str, argv: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``python -m ndso ARGV`` process run from ``src``."""
    env = dict(os.environ, PYTHONPATH=src)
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
    args = ap.parse_args()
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
            subprocess.run([sys.executable, "-c", "pass"], check=True)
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


if __name__ == "__main__":
    main()
