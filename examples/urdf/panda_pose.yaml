# A Franka Emika Panda read from a URDF (panda.urdf: see its header for source and licence)
# tracks a pose (m = 6): its tool centre point draws a 10 cm circle in 4 s while the hand
# turns 0.3 rad about the world x axis and back (slerp between the waypoint orientations).
# task: pose tracks position and orientation. An axis subset such as [x, y, z, rz] holds those
# components of the angular velocity only; with this turn about x left free its e_R.z moves by
# more than 1e-3 rad (not-tracked): see panda_yaw.yaml for a subset that tracks, and what it needs.
# Orientation waypoints are roll-pitch-yaw [rad] of the turn from the initial orientation
# (world frame), reached at the given times [s]; orientation: hold keeps the initial one.
# Run:  ndso run examples/urdf/panda_pose.yaml
id: panda-pose
title: "Panda (URDF) tracks a pose: a circle while the hand turns"
robot:
  urdf: panda.urdf              # relative to this file
  arms:
    P: {base: panda_link0, tip: panda_hand_tcp}
  acceleration_limit: 8
initial_state:
  P: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]      # Franka's "ready" pose
paths:
  P:
    shape: circle
    radius: 0.1
    duration: 4.0
    task: pose
    orientation:
      waypoints: [[0, 0, 0], [0.3, 0, 0], [0, 0, 0]]
      times: [0, 2, 4]
simulation: {duration: 4.0}
