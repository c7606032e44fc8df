"""Whole-process wall time of ``ndso run`` and ``ndso --help``: medians of several runs, warm cache.

Run:  python benchmarks/bench_startup.py [--repeat 5] [--experiment 4.1-set4] [--baseline /work/main/src]

Each command is started as a new Python process (``python -m ndso ...``) with this tree's
``src`` first on ``PYTHONPATH``; with ``--baseline SRC`` the same commands are also run from
that tree, interleaved (baseline, this, baseline, this, ...) so both see the same machine load,
and the ratios are printed. One warm-up run of each variant fills the Numba caches first (not
timed). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "src"))


def _wall(src: str, argv: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=src)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ndso", *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 3):  # 3: a run that finished outside the limits still ran
        raise SystemExit(f"{' '.join(argv)} from {src} failed ({proc.returncode}): {proc.stderr.strip()}")
    return wall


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
        times: dict[tuple[str, str], list[float]] = {}
        for name, argv in commands.items():
            for v, src in variants.items():
                if v == "baseline" and "--no-figures" in argv:
                    continue  # the option is new
                _wall(src, argv)  # warm-up: Numba caches, file-system caches
            for _ in range(args.repeat):
                for v, src in sorted(variants.items()):  # baseline first, then this tree: interleaved
                    if v == "baseline" and "--no-figures" in argv:
                        continue
                    times.setdefault((name, v), []).append(_wall(src, argv))
    print(f"whole-process wall time [s], median of {args.repeat} (min–max), warm cache, {os.cpu_count()} cores")
    head = "| command | this tree |" + (" baseline | ratio |" if args.baseline else "")
    print(head)
    print("|---|---|" + ("---|---|" if args.baseline else ""))
    for name in commands:
        t = times[(name, "this")]
        row = f"| `{name}` | {statistics.median(t):.2f} ({min(t):.2f}–{max(t):.2f}) |"
        if args.baseline:
            b = times.get((name, "baseline"))
            med = statistics.median(t)
            if b:
                row += f" {statistics.median(b):.2f} ({min(b):.2f}–{max(b):.2f}) | {statistics.median(b) / med:.2f}× |"
            else:
                base = times.get((f"ndso run {args.experiment}", "baseline"))
                ratio = f"{statistics.median(base) / med:.2f}× (vs the baseline with figures)" if base else ""
                row += f" — | {ratio} |"
        print(row)


if __name__ == "__main__":
    main()
