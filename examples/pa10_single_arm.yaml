# One PA10 (the shipped DH table) on its 0.315 m pedestal draws the paper's pentagram alone.
# Run:  ndso run examples/pa10_single_arm.yaml
id: pa10-single-arm
title: "One PA10 draws the pentagram"
robot:
  preset: pa10                  # or dh: [[a, alpha, d, offset], ...] (m, rad, m, rad), one row per joint
  arms:
    A: {xyz: [0, 0, 0.315]}     # the arm's base in the world: xyz [m], rpy [rad] (optional)
initial_state:
  A: [0, -pi/4, 0, pi/2, 0, -pi/6, 0]
limits:                         # Table 1 of the paper, left arm
  A:
    angle_lower: [-1, -2, -1, 1, -1, -2, -1]
    angle_upper: [1, 2, 1, 3, 1, 0, 1]
    velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -1.5, -1.5]
    velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
    acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
    acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
paths:
  A: {shape: pentagram, duration: 10.0}
simulation: {duration: 10.0}
