id: "4.2"
title: 'Number "47" writing'
paper: "Fig. 8, Table 4"
description: "the strokes of a 4 and a 7 in T = 2 s with rho_v = 100"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.1
limits: table1
paths:
  L: {shape: number47, height: 0.041, duration: 2.0, u_axis: [1, 0, 0], v_axis: [0, 0.7071067811865476, 0.7071067811865476]}
  R: {mirror_of: L}
scheme: {rho_p: 1, rho_v: 100}
solver: {name: lvi-pdnn, gamma: 1.0e5}
simulation: {duration: 2.0, record_dt: 0.001, network_integrator: bdf2, network_dt: 2.0e-4, control_dt: 0.001}
