# Thesis Example 6.1, link 1 (vertical axis) alone: state (x1 [m], x2 [m/s]), input u1 [N-ish, as in (6.13)].
# Sampling time 0.05 s. Obstacle (not given numerically in the thesis, chosen here): the rectangle
# 0.70 <= p_horizontal <= 0.80, 0.70 <= p_vertical <= 0.74 [m]. Its extended obstacle (6.5) for
# link 1's coordinate is the band x1 in [0.70, 0.74] (all velocities in X).
A: [[1.0, 0.05], [0.0, 1.0]]
B: [[0.0], [0.0031]]
x_lower: [0.5, -0.2]
x_upper: [1.0, 0.2]
u_lower: [-4.0]
u_upper: [4.0]
obstacle:
  A: [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
  b: [0.74, -0.70, 0.2, 0.2]
