# Two PA10 arms read from one URDF (pa10.urdf) hold one rigid object between their hands and
# carry it: the object (the frame of L's hand) follows a 5 cm circle in a vertical plane while
# turning 0.15 rad about the vertical and back; R keeps its hand's pose relative to L's hand
# fixed (relative_to: L), the closed chain through the object. All in one QP: R's six
# relative rows couple both arms' columns. summary.json reports the relative-pose error.
# Run:  ndso run examples/urdf/carry.yaml
id: carry
title: "Two PA10s (URDF) carry an object, relative pose held"
robot:
  urdf: pa10.urdf
  arms:
    L: {base: base, tip: tool, xyz: [-0.5, 0, 0]}
    R: {base: base, tip: tool, xyz: [0.5, 0, 0], rpy: [0, 0, pi]}   # must come right after L
  acceleration_limit: 6
initial_state:
  L: [0, -0.5, 0, 2.1, 0, -0.4, 0]   # hands 0.3 m apart, facing each other
  R: [0, -0.5, 0, 2.1, 0, -0.4, 0]
paths:
  L:
    shape: circle
    radius: 0.05
    duration: 4.0
    u_axis: [0, 1, 0]
    v_axis: [0, 0, 1]
    task: pose
    orientation: {waypoints: [[0, 0, 0], [0, 0, 0.15], [0, 0, 0]], times: [0, 2, 4]}
  R: {relative_to: L}
simulation: {duration: 4.0}
