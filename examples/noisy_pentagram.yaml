# The §4.1 pentagram in a real loop: noisy, one-period-late sensors and 1 % longer forearms, with
# the recommendation for real loops (docs/real-loops.md): ρ_p = 2500, ρ_v = 200 behind a measurement
# filter. Run: ndso run examples/noisy_pentagram.yaml
# It exits 3, not-tracked: joint feedback cannot see the 1 % model error (6.7 mm at the hand).
# Without the `plant:` line the same loop is tracked (2e-5 m error) and exits 0.
id: noisy-pentagram
title: "Pentagram under noise, delay and model error"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.1
limits: table1
paths:
  L: {shape: pentagram, radius: 0.182, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0.7071067811865476, 0.7071067811865476]}
  R: {mirror_of: L}
scheme: {rho_p: 2500, rho_v: 200}
solver: {name: dual-newton}          # a sampled-data solver: one QP per 1 ms control period
simulation: {duration: 4.0, record_dt: 0.001, control_dt: 0.001}
disturbances: {noise_q: 1.0e-4, noise_dq: 1.0e-3, delay: 1, seed: 1}   # rad, rad/s, control periods
# the filter between the sensors and the QP: the sensors' noise, σ_a [rad/s²], 2 s at rest first
filter: {noise_q: 1.0e-4, noise_dq: 1.0e-3, accel_noise: 3.0e-4, warmup: 2.0}
plant: {link_scale: [1, 1, 1.01, 1, 1.01, 1, 1]}                       # the real d3, d5 are 1 % longer
