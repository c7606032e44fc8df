# Three PA10 arms read from one URDF (urdf/pa10.urdf, written from the DH table), each on the URDF's
# 0.315 m pedestal around a table: A and B face each other and draw mirror-image circles, C a
# smaller circle. Different placements: three copies of the robot, no shared joints.
# Limits: the URDF's (Table 1 angles, 1.5 rad/s) and 6 rad/s² from robot.acceleration_limit.
# Run:  ndso run examples/three_arms.yaml
id: three-arms
title: "Three PA10s (URDF), three circles"
robot:
  urdf: urdf/pa10.urdf
  arms:
    A: {base: base, tip: tool, xyz: [-0.5, 0, 0]}
    B: {base: base, tip: tool, xyz: [0.5, 0, 0], rpy: [0, 0, pi]}
    C: {base: base, tip: tool, xyz: [0, 0.6, 0], rpy: [0, 0, -pi/2]}
  acceleration_limit: 6
initial_state:
  A: [0, -pi/4, 0, pi/2, 0, -pi/6, 0]
  B: [0, -pi/4, 0, pi/2, 0, -pi/6, 0]
  C: [0, -pi/4, 0, pi/2, 0, -pi/6, 0]
paths:
  A: {shape: circle, radius: 0.08, duration: 4.0}
  B: {mirror_of: A}
  C: {scaled_from: A, scale: [0.5, 0.5, 0.5]}
simulation: {duration: 4.0}
