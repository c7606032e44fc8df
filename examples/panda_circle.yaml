# A Franka Emika Panda read from a URDF (urdf/panda.urdf: see its header for source and licence)
# draws a 10 cm circle with its tool centre point in 4 s.
# Angle and velocity limits come from the URDF; a URDF has no acceleration limits, so
# robot.acceleration_limit gives them (default 10 rad/s² when left out).
# Run:  ndso run examples/panda_circle.yaml
id: panda-circle
title: "Panda (URDF) draws a circle"
robot:
  urdf: urdf/panda.urdf         # relative to this file
  arms:
    P: {base: panda_link0, tip: panda_hand_tcp}   # optional: tip_offset [m] in the tip link, xyz, rpy
  acceleration_limit: 8
initial_state:
  P: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]      # Franka's "ready" pose
paths:
  P: {shape: circle, radius: 0.1, duration: 4.0}
simulation: {duration: 4.0}
