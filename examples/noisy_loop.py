"""The compiled controller against a simulated robot whose sensors are noisy and one period late.

Run:  python examples/noisy_loop.py

The robot here is the model itself; the measurement the controller sees is θ + noise,
θ̇ + noise, and its command reaches the robot one control period later. Three loops side by
side (docs/real-loops.md): the paper's gains (ρ_p = 1, ρ_v = 200); the gains recommended when
the measurement is used as it comes (ρ_p = 625, ρ_v = 50); and the recommendation for real
loops, ρ_p = 2500, ρ_v = 200 behind a :class:`ndso.estimation.KalmanFilter` that is fed the
measurements and the command the robot is executing (the controller knows it: it sent it).
"""

import numpy as np

import ndso
from ndso.estimation import KalmanFilter

task = ndso.tasks.paper_pentagram()
n = task.system.n_joints
dt = 1e-3  # control period [s]
sigma_q, sigma_dq = 1e-4, 1e-3  # measurement noise [rad], [rad/s]

for label, settings, filtered in (
    ("paper gains", ndso.SchemeSettings(), False),
    ("no filter, rho_p = 625, rho_v = 50", ndso.SchemeSettings(rho_p=625.0, rho_v=50.0), False),
    ("filtered, rho_p = 2500, rho_v = 200", ndso.SchemeSettings(rho_p=2500.0, rho_v=200.0), True),
):
    rng = np.random.default_rng(1)
    ctl = ndso.Controller(task, settings)
    q, dq = task.q0.copy(), np.zeros(n)
    kf = KalmanFilter(n, dt, sigma_q, sigma_dq, accel_noise=3e-4) if filtered else None
    if kf is not None:  # 2 s of measurements with the robot at rest before it starts
        for _ in range(2000):
            kf.update(q + rng.normal(0.0, sigma_q, n), dq + rng.normal(0.0, sigma_dq, n), np.zeros(n))
    in_flight = np.zeros(n)  # the command sent last period, applied now
    ddq = np.zeros(n)  # the command the robot executed over the last period
    worst = 0.0
    for k in range(int(round(task.duration / dt))):
        t = k * dt
        q_meas = q + rng.normal(0.0, sigma_q, n)
        dq_meas = dq + rng.normal(0.0, sigma_dq, n)
        if kf is not None:
            q_meas, dq_meas = kf.update(q_meas, dq_meas, ddq)
        command = ctl.step(t, q_meas, dq_meas)  # an array we own: safe to keep for the next period
        ddq, in_flight = in_flight, command
        q, dq = q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq
        r_d = task.sample_paths(np.array([t + dt]))[0][0]  # where the end-effectors should be now
        worst = max(worst, float(np.max(np.abs(r_d - task.system.positions(q)))))
    print(f"{label}: max position error {worst:.2e} m, max |θ(T) − θ(0)| {np.abs(q - task.q0).max():.2e} rad")
