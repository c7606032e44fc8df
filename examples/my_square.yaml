# A user's own experiment: both arms draw a 4 cm square (mirror images) in 2 s.
# Run:  ndso run examples/my_square.yaml
id: my-square
title: "A 4 cm square"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.1
limits: table1
paths:
  L: {waypoints: [[0, 0, 0], [0.04, 0, 0], [0.04, 0.04, 0], [0, 0.04, 0]], duration: 2.0, close: true}
  R: {mirror_of: L}
scheme: {alpha: 4, beta: 4, rho_p: 1, rho_v: 200}
solver: {name: lvi-pdnn, gamma: 1.0e5}
simulation: {duration: 2.0, record_dt: 0.001, network_integrator: bdf2, network_dt: 2.0e-4}
