"""Use the compiled controller step inside your own control loop (here: a simulated one at 1 kHz).

Run:  python examples/controller_loop.py
"""

import time

import numpy as np

import ndso

task = ndso.tasks.paper_pentagram()  # the §4.1 dual-arm pentagram
ctl = ndso.Controller(task)

dt = 1e-3
q, dq = task.q0.copy(), np.zeros(14)
times = []
for k in range(int(task.duration / dt)):
    t0 = time.perf_counter()
    ddq = ctl.step(k * dt, q, dq)  # the building block: state and time in, θ̈ out
    times.append(time.perf_counter() - t0)
    q, dq = q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq  # your robot would move here
print(f"median step {np.median(times) * 1e6:.1f} µs; max |θ(T) − θ(0)| = {np.abs(q - task.q0).max():.2e} rad")
