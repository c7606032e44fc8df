# Limits and initial states of the NDSO paper (Frontiers in Neurorobotics, 2018).
source: "Zhang Z., Zhou Q., Fan W., Frontiers in Neurorobotics 12:73 (2018)"
limits:
  # Table 1: joint physical limits used in the simulations
  table1:
    L:
      angle_lower: [-1, -2, -1, 1, -1, -2, -1]
      angle_upper: [1, 2, 1, 3, 1, 0, 1]
      velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -1.5, -1.5]
      velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
      acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
      acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
    R:
      angle_lower: [-5, -2, -1, 1, -1, -2, -1]
      angle_upper: [0, 0, 1, 3, 1, 0, 1]
      velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -1.5, -1.5]
      velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
      acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
      acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
  # Table 5: velocity limits with margins (robustness experiment, section 4.5);
  # angle and acceleration limits as Table 1.
  table5:
    L:
      angle_lower: [-1, -2, -1, 1, -1, -2, -1]
      angle_upper: [1, 2, 1, 3, 1, 0, 1]
      velocity_lower: [-0.5, -1.5, -1.5, -1.5, -0.5, -0.5, -1.5]
      velocity_upper: [1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
      acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
      acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
    R:
      angle_lower: [-5, -2, -1, 1, -1, -2, -1]
      angle_upper: [0, 0, 1, 3, 1, 0, 1]
      velocity_lower: [-1.5, -1.5, -1.5, -1.5, -1.5, -0.4, -1.5]
      velocity_upper: [0.5, 1.5, 1.5, 1.5, 0.4, 1.5, 1.5]
      acceleration_lower: [-6, -6, -6, -6, -6, -6, -6]
      acceleration_upper: [6, 6, 6, 6, 6, 6, 6]
initial_states:
  # sections 4.1, 4.2, 4.4 (pentagram, "47", robustness)
  s4.1:
    L: [0, -pi/4, 0, pi/2, 0, -pi/6, 0]
    R: [-pi, -pi/4, 0, pi/2, 0, -pi/6, 0]
  # section 4.3 (coupled task) and 4.4 (pseudo-inverse comparison)
  s4.3:
    L: [0, -pi/6, 0, 3*pi/4, 0, -pi/4, 0]
    R: [-pi, -pi/6, 0, 3*pi/4, 0, -pi/4, 0]
