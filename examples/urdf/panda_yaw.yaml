# A Franka Emika Panda read from a URDF (panda.urdf: see its header for source and licence)
# draws a 10 cm circle in 4 s and holds only the hand's yaw: task [x, y, z, rz] (an axis subset).
# The rz row holds ω_z (world) to ω_d,z = 0 and leaves the turns about x and y free (the hand
# tilts by up to 0.4 rad here). Its judged error, the z component of e_R = log(R_d Rᵀ), also
# moves with those free turns (docs/equations.md, "Pose tasks"), and only the position gain ρ_p
# pulls it back: at the default gains (ρ_p = 1, ρ_v = 200) it reaches 7e-3 rad and the run is
# not-tracked. Stiff gains, critically damped (ρ_v² = 4 ρ_p: both roots −100 s⁻¹), keep it
# below 1e-3 rad. A turn about an untracked axis (panda_pose.yaml's, with [x, y, z, rz]) moves
# it by more than that even at these gains.
# Run:  ndso run examples/urdf/panda_yaw.yaml
id: panda-yaw
title: "Panda (URDF) draws a circle holding its yaw (task [x, y, z, rz])"
robot:
  urdf: panda.urdf              # relative to this file
  arms:
    P: {base: panda_link0, tip: panda_hand_tcp}
  acceleration_limit: 8
initial_state:
  P: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]      # Franka's "ready" pose
paths:
  P: {shape: circle, radius: 0.1, duration: 4.0, task: [x, y, z, rz], orientation: hold}
scheme: {rho_p: 10000, rho_v: 200}
simulation: {duration: 4.0}
