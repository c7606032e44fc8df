"""What collision avoidance costs: the crossing-arms run, and one exact solve with and without rows.

Run:  python benchmarks/bench_collision.py [--repeat 3] [--solves 2000] [--passes 5] [--only-controller]

1. The default simulation of examples/crossing_arms_avoid.yaml (two PA10s, 4 s at 1 ms, the
   exact solver, barrier rows in every QP) beside the same file without the ``collision:``
   section and with ``avoid: false`` (distances measured after the run), runs interleaved;
   medians and ratios to the run without collision checking.
2. One exact solve (DAQP) of the crossing's QP at the instant with the most rows, with and
   without those rows, interleaved; median µs per solve and the ratio.
3. The compiled controller step with 10 avoidance rows in every QP
   (:class:`ndso.collision.AvoidingController`, ``step(t, q, dq, out=buf)``) against the plain
   :meth:`ndso.Controller.step` on the same task and states, passes interleaved: the crossing's
   paths with the hands passing 0.24 m apart (centres; ``--offset``), ten of its link pairs, an
   influence distance of 2 m so that all ten rows are in every QP. The states are those of a
   closed loop driven by the avoiding controller; medians over the steps answered in compiled
   code, over those where some row bound θ̈ (the rows' dual Newton ran), and the ratios.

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

from ndso import Controller
from ndso.collision import AvoidanceSettings, AvoidingController, CollisionModel, avoidance_rows, with_rows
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


def _ten_rows_case(offset: float):
    """The crossing task with the hands' turning points ±offset [m] apart in y, ten pairs, all always in range."""
    spec = copy.deepcopy(load_experiment(FILE).spec)
    spec["paths"]["L"]["waypoints"] = [[0, 0, 0], [0.4, offset, 0], [0, 0, 0]]
    spec["paths"]["R"]["waypoints"] = [[0, 0, 0], [-0.4, -offset, 0], [0, 0, 0]]
    exp = build_experiment(spec)
    full = CollisionModel(exp.task.system, link_radius=0.05)
    model = CollisionModel(exp.task.system, pairs=list(full.pairs[:10]), link_radius=0.05)
    return exp, model, AvoidanceSettings(margin=0.05, influence=2.0)


def bench_controller(passes: int, offset: float) -> None:
    """Median step of AvoidingController (10 rows) and Controller on the same states, passes interleaved."""
    exp, model, settings = _ten_rows_case(offset)
    task, n, dt = exp.task, exp.task.system.n_joints, 1e-3
    ctl = AvoidingController(task, exp.settings, avoidance=settings, model=model)
    q, dq, x = task.q0.copy(), np.zeros(n), np.empty(n)
    states, kind = [], []
    for i in range(int(round(task.duration / dt))):  # the closed loop whose states are replayed
        t = i * dt
        states.append((t, q.copy(), dq.copy()))
        ctl.step(t, q, dq, out=x)
        assert ctl.last_rows == 10
        kind.append("fallback" if ctl.fallbacks > sum(k == "fallback" for k in kind) else
                    "bound" if ctl.last_rows_bound else "met")  # fmt: skip
        q, dq = q + dt * dq + 0.5 * dt * dt * x, dq + dt * x
    times: dict[str, list[float]] = {"plain": [], "avoid": []}
    buf = np.empty(n)
    for rep in range(2 * passes + 1):
        which = "avoid" if rep % 2 else "plain"
        c = AvoidingController(task, exp.settings, avoidance=settings, model=model) if which == "avoid" else \
            Controller(task, exp.settings)  # fmt: skip
        per = []
        for t, q, dq in states:
            t0 = time.perf_counter()
            c.step(t, q, dq, out=buf)
            per.append(time.perf_counter() - t0)
        if rep > 1:  # the first pass of each compiles and warms up
            times[which].append(per)
    kinds = np.array(kind)
    plain = np.array(times["plain"]) * 1e6
    avoid = np.array(times["avoid"]) * 1e6
    compiled = kinds != "fallback"
    bound = kinds == "bound"
    pm, am = float(np.median(plain[:, compiled])), float(np.median(avoid[:, compiled]))
    pb, ab = float(np.median(plain[:, bound])), float(np.median(avoid[:, bound]))
    print(f"  {len(states)} steps with 10 rows each: {int(compiled.sum())} in compiled code "
          f"({int(bound.sum())} with some row binding), {int((~compiled).sum())} infeasible "
          "(exact solver in Python)")  # fmt: skip
    print(f"  Controller.step (out=buf)            median {pm:7.2f} µs")
    print(f"  AvoidingController.step, 10 rows     median {am:7.2f} µs  ratio {am / pm:4.2f}")
    print(f"  at the binding steps: Controller     median {pb:7.2f} µs")
    print(f"  at the binding steps: 10 rows        median {ab:7.2f} µs  ratio {ab / pb:4.2f}")


def main() -> None:
    """Parse the arguments and print both measurements."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--solves", type=int, default=2000)
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--offset", type=float, default=0.12)
    ap.add_argument("--only-controller", action="store_true")
    args = ap.parse_args()
    if not args.only_controller:
        print(f"crossing arms ({FILE}), {args.repeat} interleaved rounds:")
        last = bench_runs(args.repeat)
        bench_solve(last["avoidance"], args.solves)
    print(f"controller step with 10 avoidance rows, {args.passes} interleaved passes each:")
    bench_controller(args.passes, args.offset)


if __name__ == "__main__":
    main()
