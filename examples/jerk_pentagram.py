"""The pentagram with and without a jerk bound of 80 rad/s³: the jerk over time, with its bound.

Run:  python examples/jerk_pentagram.py [--out DIR]

Writes DIR/jerk-pentagram.png (default runs/jerk; docs/img/ holds a copy) and prints the peaks.
"""

import argparse
import os

import ndso
from ndso.config import load_experiment
from ndso.report.jerk import jerk_figure

HERE = os.path.dirname(os.path.abspath(__file__))

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--out", default="runs/jerk")  # not results/: that is ndso reproduce's folder
args = ap.parse_args()
os.makedirs(args.out, exist_ok=True)
exp = load_experiment(os.path.join(HERE, "jerk_pentagram.yaml"))
bounded = exp.run()
free = ndso.simulate(ndso.tasks.paper_pentagram(), exp.settings, exp.solver)
figure = os.path.join(args.out, "jerk-pentagram.png")
jerk_figure({"no jerk bound": free, "jerk ≤ 80 rad/s³": bounded}, figure)
for label, res in (("no bound", free), ("bounded", bounded)):
    m = res.metrics
    jerk = m.max_jerk["L"] if m.max_jerk else None
    peak = "" if jerk is None else f", max jerk {jerk.value:.1f} rad/s³ (bound {jerk.bound:g})"
    print(f"{label}: max error {m.max_error_m:.2e} m, infeasible instants {m.infeasible_steps}{peak}")
print(f"wrote {figure}")
