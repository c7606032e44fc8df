id: "4.1-cycles-set1"
title: "Pentagram 10 times in a row without the repetitive criterion (set 1), then 2 s at rest"
paper: "§4.1 (Fig. 3A over cycles)"
description: "d = 0: the drift accumulates cycle after cycle"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.1
limits: table1
paths:
  L: {shape: pentagram, radius: 0.182, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0.7071067811865476, 0.7071067811865476], repeat: 10, settle: 2.0}
  R: {mirror_of: L}
scheme: {repetitive: false, rho_p: 1, rho_v: 200}
solver: {name: lvi-pdnn, gamma: 1.0e5}
simulation: {duration: 42.0, record_dt: 0.001, network_integrator: bdf2, network_dt: 2.0e-4, control_dt: 0.001}
compare_with: "4.1-cycles"
