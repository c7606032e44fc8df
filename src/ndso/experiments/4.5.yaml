id: "4.5"
title: "Robustness: perturbed LVI-PDNN"
paper: "Fig. 12, Table 6"
description: "network (62) with random differentiation and implementation errors (64), Table 5 velocity limits"
robot: pa10
layout: {separation: 1.0}
initial_state: s4.1
limits: table5
paths:
  L: {shape: pentagram, radius: 0.182, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0.7071067811865476, 0.7071067811865476]}
  R: {mirror_of: L}
scheme: {rho_p: 1, rho_v: 200}
solver: {name: lvi-pdnn-perturbed, gamma: 1.0e5}
simulation: {duration: 4.0, record_dt: 0.001, network_integrator: bdf2, network_dt: 2.0e-4, control_dt: 0.001}
seed: 2018
compare_with: "4.1-set4"
