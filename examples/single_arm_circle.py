"""One PA10 arm drawing a circle with a path defined by the user's own functions.

Run:  python examples/single_arm_circle.py
"""

import numpy as np

from ndso.paths import FunctionPath
from ndso.robot import MultiArm, pa10_chain, paper_initial_state, paper_limits
from ndso.scheme import SchemeSettings
from ndso.simulation import simulate
from ndso.task import Task

arm = MultiArm([pa10_chain("L")])  # one arm is a valid use
q0 = paper_initial_state("s4.1")["L"]
start = arm.positions(q0)
R, T = 0.05, 3.0
w = np.pi / (2 * T)


def phi(t):  # φ(t) = 2π sin²(πt/2T): starts and ends at rest
    return 2 * np.pi * np.sin(w * t) ** 2, 2 * np.pi * w * np.sin(2 * w * t), 4 * np.pi * w**2 * np.cos(2 * w * t)


def r(t):
    p, _, _ = phi(t)
    return start + R * np.column_stack([np.cos(p) - 1, np.sin(p), 0 * t])


def dr(t):
    p, dp, _ = phi(t)
    return R * np.column_stack([-np.sin(p) * dp, np.cos(p) * dp, 0 * t])


def ddr(t):
    p, dp, ddp = phi(t)
    return R * np.column_stack([-np.cos(p) * dp**2 - np.sin(p) * ddp, -np.sin(p) * dp**2 + np.cos(p) * ddp, 0 * t])


task = Task(arm, [FunctionPath(r, dr, ddr, T)], [paper_limits("table1")["L"]], q0)
res = simulate(task, SchemeSettings(), "lvi-pdnn")
m = res.metrics
print(
    f"max |drift| {m.max_abs_drift_rad:.2e} rad, max error {m.max_position_error_m['L']:.2e} m, "
    f"limit excess {m.max_limit_excess.max():.1e}"
)
