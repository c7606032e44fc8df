"""The controller's slowest steps on a task with infeasible instants: work or machine jitter?

Run:  python benchmarks/bench_worst_step.py [--passes 5] [--duration 3.4]

The pentagram drawn in ``--duration`` seconds is solved once by the exact solver for its states
(3.4 s: 985 of its 3,401 instants infeasible); then ``--passes`` fresh controllers step through
those states in order, each step timed. A slow step that is the controller's own work is slow
in every pass at the same state; a preemption by the machine lands on a different state each
pass. Prints, per pass, the largest and the 99th-percentile infeasible step and where the
largest was; the largest per-state median over the passes (the worst step with jitter taken
out); and how many steps took more than 100 µs. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ndso.controller import Controller
from ndso.simulation import SimulationOptions, simulate
from ndso.tasks import paper_pentagram


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--duration", type=float, default=3.4,
                    help="pentagram duration [s]; the paper's 4 s has no infeasible instant")  # fmt: skip
    args = ap.parse_args()
    task = paper_pentagram(duration=args.duration)
    ref = simulate(task, None, "exact", SimulationOptions(duration=args.duration))
    states = [(float(t), q, dq) for t, q, dq in zip(ref.t, ref.q, ref.dq, strict=True)]
    bad = ref.infeasible.astype(bool)
    if not bad.any():
        raise SystemExit(f"the {args.duration} s pentagram has no infeasible instant: give a shorter --duration (3.4)")
    times = np.empty((args.passes, len(states)))
    for p in range(args.passes + 1):  # pass 0 compiles and warms up
        ctl = Controller(task)
        for i, (t, q, dq) in enumerate(states):
            t0 = time.perf_counter()
            ctl.step(t, q, dq)
            if p:
                times[p - 1, i] = (time.perf_counter() - t0) * 1e6
    print(f"{args.duration} s pentagram: {int(bad.sum())} of {len(states)} instants infeasible, {args.passes} passes")
    print("| pass | infeasible max [µs] | at instant | infeasible p99 [µs] |")
    print("|---|---|---|---|")
    for p in range(args.passes):
        row = times[p, bad]
        at = int(np.flatnonzero(bad)[row.argmax()])
        print(f"| {p + 1} | {row.max():.1f} | {at} | {np.percentile(row, 99):.1f} |")
    med = np.median(times, axis=0)
    print(f"\nworst per-state median: infeasible {med[bad].max():.1f} µs, feasible {med[~bad].max():.1f} µs; "
          f"steps over 100 µs: {int((times > 100).sum())} of {times.size}")  # fmt: skip


if __name__ == "__main__":
    main()
