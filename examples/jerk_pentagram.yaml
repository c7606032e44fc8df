# The §4.1 pentagram with a jerk bound of 80 rad/s³ on every joint (beyond the paper; the unbounded
# run reaches 105 rad/s³ where a limit switches on). The sampled-data loop folds |θ⃛| ≤ j into the
# box of θ̈ through the previous command (docs/real-loops.md#jerk-bounds).
# Run: ndso run examples/jerk_pentagram.yaml   (summary.json: max_jerk with its bound per arm)
id: jerk-pentagram
title: "Pentagram with a jerk bound of 80 rad/s³"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.1
limits:            # Table 1 of the paper, plus jerk [rad/s³] per joint
  L:
    angle_lower: [-1, -2, -1, 1, -1, -2, -1]
    angle_upper: [1, 2, 1, 3, 1, 0, 1]
    velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -1.5, -1.5]
    velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
    acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
    acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
    jerk: [80, 80, 80, 80, 80, 80, 80]
  R:
    angle_lower: [-5, -2, -1, 1, -1, -2, -1]
    angle_upper: [0, 0, 1, 3, 1, 0, 1]
    velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -1.5, -1.5]
    velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
    acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
    acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
    jerk: [80, 80, 80, 80, 80, 80, 80]
paths:
  L: {shape: pentagram, radius: 0.182, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0.7071067811865476, 0.7071067811865476]}
  R: {mirror_of: L}
scheme: {rho_p: 1, rho_v: 200}
solver: {name: dual-newton}          # jerk bounds act on the sampled-data loop: one QP per 1 ms control period
simulation: {duration: 4.0, record_dt: 0.001, control_dt: 0.001}
