# Thesis Example 6.1, link 2 (horizontal axis) alone: state (x3 [m], x4 [m/s]), input u2.
# Extended obstacle (6.5) of the rectangle 0.70 <= p_h <= 0.80, 0.70 <= p_v <= 0.74 [m]: link 2
# (from the column at p_h = 0 to the end effector at p_h = x3) hits it for every x3 >= 0.70, so the
# band is x3 in [0.70, 1.0] (workspace bound), cf. Fig. 6.4.
A: [[1.0, 0.05], [0.0, 1.0]]
B: [[0.0], [0.0016]]
x_lower: [0.5, -0.2]
x_upper: [1.0, 0.2]
u_lower: [-4.0]
u_upper: [4.0]
obstacle:
  A: [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
  b: [1.0, -0.70, 0.2, 0.2]
