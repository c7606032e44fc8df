"""What collision avoidance costs: the crossing-arms run, and one exact solve with and without rows.

Run:  python benchmarks/bench_collision.py [--repeat 3] [--solves 2000]

1. The default simulation of examples/crossing_arms_avoid.yaml (two PA10s, 4 s at 1 ms, the
   exact solver, barrier rows in every QP) beside the same file without the ``collision:``
   section and with ``avoid: false`` (distances measured after the run), runs interleaved;
   medians and ratios to the run without collision checking.
2. One exact solve (DAQP) of the crossing's QP at the instant with the most rows, with and
   without those rows, interleaved; median µs per solve and the ratio.

Not part of the test suite: medians and ratios only.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import statistics
import time

import numpy as np

from ndso.collision import avoidance_rows, with_rows
from ndso.config import build_experiment, load_experiment
from ndso.scheme import build_qp
from ndso.solvers import ExactQPSolver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILE = os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml")


def _variants():
    exp = load_experiment(FILE)
    plain = copy.deepcopy(exp.spec)
    plain.pop("collision")
    measured = copy.deepcopy(exp.spec)
    measured["collision"]["avoid"] = False
    return {"no collision checking": build_experiment(plain), "measure only": build_experiment(measured),
            "avoidance": exp}  # fmt: skip


def bench_runs(repeat: int) -> dict:
    """Wall time [s] of each variant's whole run, interleaved; returns the results of the last round too."""
    runs = _variants()
    times: dict[str, list[float]] = {k: [] for k in runs}
    last = {}
    for exp in runs.values():  # compile the kernels on a short run
        full = exp.options
        exp.options = dataclasses.replace(full, duration=0.05)
        exp.run()
        exp.options = full
    for _ in range(repeat):
        for k, exp in runs.items():
            t0 = time.perf_counter()
            last[k] = exp.run()
            times[k].append(time.perf_counter() - t0)
    base = statistics.median(times["no collision checking"])
    for k, v in times.items():
        med = statistics.median(v)
        c = last[k].config.get("collision")
        extra = "" if c is None else f", min distance {c['min_distance_m']:.4f} m"
        print(f"  {k:22s} median {med:7.2f} s  ratio {med / base:5.2f}{extra}")
    return last


def bench_solve(res, n: int) -> None:
    """Median time of one exact solve with and without the rows, at the recorded instant with the most rows."""
    exp = load_experiment(FILE)
    model, settings = exp.collision.model, exp.collision.settings
    counts = [avoidance_rows(exp.task.system, model, q, dq, settings).n_rows for q, dq in zip(res.q[::20], res.dq[::20],
                                                                                            strict=True)]  # fmt: skip
    i = 20 * int(np.argmax(counts))
    q, dq = res.q[i], res.dq[i]
    qp = build_qp(exp.task, exp.settings, float(res.t[i]), q, dq)
    rows = avoidance_rows(exp.task.system, model, q, dq, settings)
    qp_rows = with_rows(qp, rows)
    solver = ExactQPSolver()
    t_plain, t_rows = [], []
    for _ in range(n):
        t0 = time.perf_counter()
        solver.solve(qp)
        t_plain.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        solver.solve(qp_rows)
        t_rows.append(time.perf_counter() - t0)
    a, b = statistics.median(t_plain) * 1e6, statistics.median(t_rows) * 1e6
    print(f"  exact solve at t = {res.t[i]:.3f} s: without rows {a:7.1f} µs, with {rows.n_rows} rows {b:7.1f} µs, "
          f"ratio {b / a:4.2f}")  # fmt: skip


def main() -> None:
    """Parse the arguments and print both measurements."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--solves", type=int, default=2000)
    args = ap.parse_args()
    print(f"crossing arms ({FILE}), {args.repeat} interleaved rounds:")
    last = bench_runs(args.repeat)
    bench_solve(last["avoidance"], args.solves)


if __name__ == "__main__":
    main()
