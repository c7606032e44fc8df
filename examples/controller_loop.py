"""Use the compiled controller step inside your own control loop (here: a simulated one at 1 kHz).

Run:  python examples/controller_loop.py

The second loop asks for the pentagram in 3.5 s instead of 4: at some instants no θ̈ inside the
joint limits meets the task, and the step answers with the θ̈ of least task violation (the
limits win), still in compiled code; ``last_status`` says which kind of answer it was.
"""

import time

import numpy as np

import ndso
from ndso.report.reproduce import COMPILE_NOTICE, kernels_cached

if not kernels_cached():  # a first run: say why nothing appears for a minute or two
    print(COMPILE_NOTICE, flush=True)
for duration in (4.0, 3.5):
    task = ndso.tasks.paper_pentagram(duration=duration)  # the §4.1 dual-arm pentagram
    ctl = ndso.Controller(task)
    dt = 1e-3
    q, dq = task.q0.copy(), np.zeros(14)
    ddq = np.empty(14)  # the step writes θ̈ here (step(t, q, dq) without out= returns a new array)
    times, infeasible = [], 0
    for k in range(int(task.duration / dt)):
        t0 = time.perf_counter()
        ctl.step(k * dt, q, dq, out=ddq)  # the building block: state and time in, θ̈ out
        times.append(time.perf_counter() - t0)
        infeasible += ctl.last_status == ndso.SolveStatus.INFEASIBLE
        q, dq = q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq  # your robot would move here
    slowest = max(times[1:])  # the first call loads the compiled kernels
    print(f"{duration} s pentagram: median step {np.median(times) * 1e6:.1f} µs, slowest {slowest * 1e6:.0f} µs; "
          f"{infeasible} infeasible instants; max |θ(T) − θ(0)| = {np.abs(q - task.q0).max():.2e} rad")
