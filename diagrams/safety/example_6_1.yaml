# Thesis Example 6.1, whole 2-DOF Cartesian robot (6.13): x = (x1, x2, x3, x4) =
# (height of link 2 [m], its velocity [m/s], end-effector horizontal position [m], its velocity [m/s]).
# Extended obstacle (6.5)-(6.6) of the rectangle 0.70 <= p_h <= 0.80, 0.70 <= p_v <= 0.74 [m]
# (column of link 1 at p_h = 0): x1 in [0.70, 0.74] and x3 in [0.70, 1.0], velocities within X.
A: [[1.0, 0.05, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.05], [0.0, 0.0, 0.0, 1.0]]
B: [[0.0, 0.0], [0.0031, 0.0], [0.0, 0.0], [0.0, 0.0016]]
x_lower: [0.5, -0.2, 0.5, -0.2]
x_upper: [1.0, 0.2, 1.0, 0.2]
u_lower: [-4.0, -4.0]
u_upper: [4.0, 4.0]
obstacle:
  A: [[1.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0],
      [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]]
  b: [0.74, -0.70, 0.2, 0.2, 1.0, -0.70, 0.2, 0.2]
