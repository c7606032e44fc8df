# Mitsubishi PA10 (7 revolute joints), standard DH, base frame at the shoulder.
# Source: the PA10 kinematics used in the published code of the authors' group
# (Zhang Y. et al.; docs/equations.md, "The robot model"). The 0.315 m column below the
# shoulder is drawn in figures but is not part of f(q).
# Checks: f(0) = (0, 0, 1.03) m; f([0, -pi/4, 0, pi/2, 0, -pi/4, 0]) = (0.03536, 0, 0.75175) m.
name: pa10
source: "PA10 kinematics of the published code of Zhang Y. et al. (standard DH); see docs/equations.md"
pedestal_height_m: 0.315
# rows: [a (m), alpha (rad), d (m), offset (rad)]
dh:
  - [0.0, -1.5707963267948966, 0.0, 0.0]
  - [0.0, 1.5707963267948966, 0.0, 0.0]
  - [0.0, -1.5707963267948966, 0.45, 0.0]
  - [0.0, 1.5707963267948966, 0.0, 0.0]
  - [0.0, -1.5707963267948966, 0.50, 0.0]
  - [0.0, 1.5707963267948966, 0.0, 0.0]
  - [0.0, 0.0, 0.08, 0.0]
