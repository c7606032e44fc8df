# One PA10 draws a circle tilted 20° from the horizontal just above a table top (the plane
# z = 0.21 m, 0.105 m below its shoulder): the hand passes 3 mm above the margin d_safe = 0.05 m.
# The barrier rows of the hand, forearm and upper arm against the table are in every QP; they hold
# and the task is kept (outcome tracked, exit 0), the smallest distance ≥ d_safe.
# Run: ndso run examples/table_circle.yaml   (summary.json: collision; distance.png)
id: table-circle
title: "One PA10 draws a circle just above a table"
robot:
  preset: pa10
  arms:
    A: {xyz: [0, 0, 0.315]}
initial_state:
  A: [0, 0.1, 0, 2.3, 0, -0.2, 0]
limits:
  A:
    angle_lower: [-1, -2, -1, 1, -1, -2, -1]
    angle_upper: [1, 2, 1, 3, 1, 0, 1]
    velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -1.5, -1.5]
    velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
    acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
    acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
paths:
  A: {shape: circle, radius: 0.1, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0.9404254356406998, -0.34]}
solver: {name: exact}
simulation: {duration: 4.0, record_dt: 0.001, control_dt: 0.001}
collision:
  obstacles:
    - {type: plane, name: table, normal: [0, 0, 1], offset: 0.21}   # free side: normalᵀx ≥ offset [m]
  margin: 0.05
