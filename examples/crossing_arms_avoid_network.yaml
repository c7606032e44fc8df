# examples/crossing_arms_avoid.yaml with the default solver, the LVI-PDNN network (BDF2 at 200 µs):
# the barrier rows join the network's QP at every integration step, one multiplier per pair
# (docs/equations.md, "Avoidance rows in the network"). The smallest distance stays at the
# margin d_safe = 0.05 m; near the crossing the rows and the task cannot both be met, and the
# network, as the exact solver, keeps the rows and gives up the task (outcome not-tracked with
# its infeasible instants; exit 3).
# Run: ndso run examples/crossing_arms_avoid_network.yaml
id: crossing-arms-avoid-network
title: "Two PA10 arms whose hands cross, with avoidance, solved by the network"
robot: pa10
layout: {separation: 0.6}
initial_state: s4.1
limits: table1
paths:
  L: {waypoints: [[0, 0, 0], [0.4, 0.03, 0], [0, 0, 0]], duration: 4.0}
  R: {waypoints: [[0, 0, 0], [-0.4, -0.03, 0], [0, 0, 0]], duration: 4.0}
simulation: {duration: 4.0, record_dt: 0.001}   # the network: BDF2 at network_dt = 2e-4 s (the default)
collision:
  radius: 0.05       # [m], every link
  margin: 0.05       # d_safe [m]
  influence: 0.3     # rows for the pairs closer than this [m]
  k1: 20             # barrier gains [1/s], [1/s²]: critically damped, ω = 10 1/s
  k2: 100
