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
# Joint drifts reported by the paper [rad], joints 1..7 per arm.
drift_tables:
  table3:   # pentagram, full NDSO (4.1 set 4)
    L: [3.68924e-3, 1.12535e-4, -8.00902e-4, 6.05971e-5, -6.14706e-3, -1.44414e-3, 0.0]
    R: [-3.68924e-3, 1.12535e-4, 8.00902e-4, 6.05971e-5, 6.14706e-3, -1.44414e-3, 0.0]
  table4:   # number "47" (4.2)
    L: [1.78619e-3, 1.40074e-4, -3.31570e-4, 7.76503e-5, -2.15183e-3, -1.79191e-3, 0.0]
    R: [-1.30848e-3, 4.72086e-5, 2.97110e-4, 2.60082e-5, 2.39140e-3, -6.03425e-4, 0.0]
  table6:   # pentagram, perturbed LVI-PDNN (4.5)
    L: [3.89070e-3, 1.86462e-4, -8.38750e-4, -3.11366e-5, -5.90065e-3, -1.51023e-3, -6.41855e-6]
    R: [-3.54920e-3, -1.56336e-5, 7.25769e-4, 2.49020e-4, 5.66373e-3, -8.71307e-4, 1.68829e-5]
