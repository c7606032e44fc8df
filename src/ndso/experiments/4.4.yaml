id: "4.4"
title: "Pseudo-inverse method on the coupled task"
paper: "Fig. 10"
description: "(63) with the same r_af and b: it knows no limits"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.3
limits: table1
paths:
  L: {shape: pentagram, radius: 0.103, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0.7071067811865476, 0.7071067811865476]}
  R: {scaled_from: L, scale: [1, 0.5, 0.5]}
scheme: {rho_p: 1, rho_v: 200}
solver: {name: pinv}
simulation: {duration: 4.0, record_dt: 0.001, network_integrator: bdf2, network_dt: 2.0e-4, control_dt: 0.001}
compare_with: "4.3"
