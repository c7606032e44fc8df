"""Use the compiled controller step inside your own control loop (here: a simulated one at 1 kHz).

Run:  python examples/controller_loop.py
"""

import time

import numpy as np

from ndso.controller import Controller
from ndso.paths import MirroredPath, pentagram
from ndso.robot import dual_arm, paper_initial_state, paper_limits
from ndso.task import Task

arms = dual_arm()
q0 = paper_initial_state("s4.1")
start = arms.positions(np.concatenate([q0["L"], q0["R"]]))
left = pentagram(start[:3])
task = Task(arms, {"L": left, "R": MirroredPath(left, start[3:])}, paper_limits("table1"), q0)
ctl = Controller(task)

dt = 1e-3
q, dq = task.q0.copy(), np.zeros(14)
times = []
for k in range(int(task.duration / dt)):
    t0 = time.perf_counter()
    ddq = ctl.step(k * dt, q, dq)  # the building block: state and time in, θ̈ out
    times.append(time.perf_counter() - t0)
    q, dq = q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq  # your robot would move here
print(f"median step {np.median(times) * 1e6:.1f} µs; max |θ(T) − θ(0)| = {np.abs(q - task.q0).max():.2e} rad")
