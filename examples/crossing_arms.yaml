# Two PA10 arms 0.6 m apart whose hands cross: each hand moves 0.4 m towards the other arm's side
# and back, 3 cm to the side of the other's line. Collision checking is on but avoidance is off
# (collision.avoid: false): the distances are measured, the QP is the paper's. The hands pass
# through each other — the smallest distance goes negative (about −0.064 m, L.link7 / R.link7) and
# the run's outcome is "collision" (exit 3). examples/crossing_arms_avoid.yaml is the same with
# avoidance. Keys of collision: docs/collision.md, "Experiment files".
# Run: ndso run examples/crossing_arms.yaml   (summary.json: collision; distance.png)
id: crossing-arms
title: "Two PA10 arms whose hands cross, no avoidance"
robot: pa10
layout: {separation: 0.6}
initial_state: s4.1
limits: table1
paths:
  L: {waypoints: [[0, 0, 0], [0.4, 0.03, 0], [0, 0, 0]], duration: 4.0}
  R: {waypoints: [[0, 0, 0], [-0.4, -0.03, 0], [0, 0, 0]], duration: 4.0}
solver: {name: exact}
simulation: {duration: 4.0, record_dt: 0.001, control_dt: 0.001}
collision:
  avoid: false       # measure only
  radius: 0.05       # every link's capsule radius [m] (the default)
