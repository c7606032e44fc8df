"""The compiled controller against a simulated robot whose sensors are noisy and one period late.

Run:  python examples/noisy_loop.py

The robot here is the model itself; the measurement the controller sees is θ + noise,
θ̇ + noise, and its command reaches the robot one control period later. The paper's gains
(ρ_p = 1, ρ_v = 200) and the gains recommended for real loops (ρ_p = 625, ρ_v = 50, see
docs/real-loops.md) are run side by side.
"""

import numpy as np

import ndso

task = ndso.tasks.paper_pentagram()
dt = 1e-3  # control period [s]
sigma_q, sigma_dq = 1e-4, 1e-3  # measurement noise [rad], [rad/s]

for label, settings in (("paper gains", ndso.SchemeSettings()),
                        ("recommended", ndso.SchemeSettings(rho_p=625.0, rho_v=50.0))):  # fmt: skip
    rng = np.random.default_rng(1)
    ctl = ndso.Controller(task, settings)
    q, dq = task.q0.copy(), np.zeros(task.system.n_joints)
    in_flight = np.zeros(task.system.n_joints)  # the command sent last period, applied now
    worst = 0.0
    for k in range(int(round(task.duration / dt))):
        t = k * dt
        q_meas = q + rng.normal(0.0, sigma_q, q.shape)
        dq_meas = dq + rng.normal(0.0, sigma_dq, dq.shape)
        command = ctl.step(t, q_meas, dq_meas)  # an array we own: safe to keep for the next period
        ddq, in_flight = in_flight, command
        q, dq = q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq
        r_d = task.sample_paths(np.array([t + dt]))[0][0]  # where the end-effectors should be now
        worst = max(worst, float(np.max(np.abs(r_d - task.system.positions(q)))))
    print(f"{label}: max position error {worst:.2e} m, max |θ(T) − θ(0)| {np.abs(q - task.q0).max():.2e} rad")
