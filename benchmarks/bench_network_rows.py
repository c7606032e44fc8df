"""The default simulation (LVI-PDNN network, BDF2 at 200 µs) of the crossing arms, with avoidance against without.

Run:  python benchmarks/bench_network_rows.py [--repeat 3] [--duration 4.0]

The task of examples/crossing_arms_avoid.yaml (two PA10s whose hands cross, 4 s) simulated by
the network without collision checking and with the barrier rows in the network
(docs/equations.md, "Avoidance rows in the network": 11 row slots, one implicit block of 31),
compiled first, the two runs interleaved; prints the median wall times and their ratio. Not
part of the test suite: medians and ratios only.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main() -> None:
    """Time the two runs, interleaved, and print the medians and their ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=4.0)
    args = ap.parse_args()
    from ndso.config import load_experiment
    from ndso.simulation import SimulationOptions, simulate

    exp = load_experiment(os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml"))
    opts = SimulationOptions(duration=args.duration, record_dt=exp.options.record_dt)
    runs = {"without": None, "with avoidance": exp.collision}
    for collision in runs.values():  # compile
        simulate(exp.task, exp.settings, "lvi-pdnn", SimulationOptions(duration=0.01), collision=collision)
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.repeat):
        for name, collision in runs.items():
            t0 = time.perf_counter()
            res = simulate(exp.task, exp.settings, "lvi-pdnn", opts, collision=collision)
            times[name].append(time.perf_counter() - t0)
            if collision is not None:
                c = res.config["collision"]
                print(f"  with avoidance: min distance {c['min_distance_m']:.7f} m (margin {c['margin_m']} m)")
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"{k:>15}: median {v:.2f} s over {args.repeat} ({', '.join(f'{t:.2f}' for t in times[k])})")
    print(f"ratio with / without: {med['with avoidance'] / med['without']:.2f}")


if __name__ == "__main__":
    main()
