"""Sweep throughput on a local Dask cluster: runs per second with 1 and 2 workers, and the ratio.

Run:  python benchmarks/bench_sweep.py [--runs 16] [--base 4.2]

Each configuration computes the same runs into a fresh folder; the time includes starting the
local cluster (reported separately). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from ndso.sweep import load_sweep, run_sweep  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--base", default="4.2")
    args = ap.parse_args()
    scales = [round(0.5 + 0.5 * k / max(args.runs - 1, 1), 4) for k in range(args.runs)]
    with tempfile.TemporaryDirectory() as d:
        spec_file = os.path.join(d, "bench.yaml")
        with open(spec_file, "w") as fh:
            fh.write(f'sweep: bench\nbase: "{args.base}"\ngrid:\n  path_scale: {scales}\n')
        spec = load_sweep(spec_file)
        rows = ["| workers | runs | wall [s] | runs/s | ratio to 1 worker |", "|---|---|---|---|---|"]
        rate1 = None
        for workers in (1, 2):
            out = os.path.join(d, f"out{workers}")
            t0 = time.perf_counter()
            stats = run_sweep(spec, out, workers=workers)
            wall = time.perf_counter() - t0
            rate = stats["computed"] / wall
            rate1 = rate1 or rate
            rows.append(f"| {workers} | {stats['computed']} | {wall:.1f} | {rate:.2f} | {rate / rate1:.2f}× |")
    print(f"base experiment {args.base}, path_scale grid of {args.runs} points (wall includes cluster start)")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
