# examples/crossing_arms.yaml with avoidance: every QP gets one row d̈ + k₁ḋ + k₂(d − d_safe) ≥ 0
# per pair of bodies within the influence distance (docs/collision.md). The smallest distance
# stays at the margin d_safe = 0.05 m. The hands cannot pass each other 3 cm apart, so near the
# crossing the exact solver keeps the limits and the rows and gives up the task: the run reports
# the loss of tracking (outcome not-tracked, with the infeasible instants; exit 3). The task is
# tracked until the arms come within the influence distance; the rows then brake them apart, and
# the paper's feedback gains (ρ_p = 1) correct the position error left behind only slowly.
# Run: ndso run examples/crossing_arms_avoid.yaml
id: crossing-arms-avoid
title: "Two PA10 arms whose hands cross, with avoidance"
robot: pa10
layout: {separation: 0.6}
initial_state: s4.1
limits: table1
paths:
  L: {waypoints: [[0, 0, 0], [0.4, 0.03, 0], [0, 0, 0]], duration: 4.0}
  R: {waypoints: [[0, 0, 0], [-0.4, -0.03, 0], [0, 0, 0]], duration: 4.0}
solver: {name: exact}              # the solver that honours inequality rows
simulation: {duration: 4.0, record_dt: 0.001, control_dt: 0.001}
collision:
  radius: 0.05       # [m], every link
  margin: 0.05       # d_safe [m]
  influence: 0.3     # rows for the pairs closer than this [m]
  k1: 20             # barrier gains [1/s], [1/s²]: critically damped, ω = 10 1/s
  k2: 100
