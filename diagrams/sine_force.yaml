# Predictive path following with force control (problem 4.41), thesis Fig. 5.5: the sine of
# Table C.3, 5 N along the fixed axis y1 (admittance.direction axis, axis [1, 0]) with the
# zero-stiffness admittance, against a linear-spring wall of 5e3 N/m shaped like the sine on
# its +y1 side. The sine's normal n (tangent rotated +90 deg) has n . [1, 0] < 0 everywhere
# (the path runs up in y2, so n points to -y1), hence side -1: the material lies along -n = +y1,
# where d points, and the depth side * n . (y - p) grows as the tool moves along +y1.
# Weights of Table C.2's force column; its torque bounds +-6 / +-3 N m suffice (at most
# 2.8 / 2.3 N m, mpfc_drake.feasibility). b = 6.5 sqrt(5e3 * 1) from the damping rule.
description: NMPC + zero-stiffness admittance, thesis sine, 5 N along y1 on a 5e3 N/m wall (Fig. 5.5)
path:
  kind: sine
  start: [0.45, 0.4]
  end: [0.45, 0.55]
  amplitude: 0.01
environment:
  kind: spring
  stiffness: 5000.0
  side: -1.0
controller:
  kind: nmpc
  solver: rti
  period: 0.003
  horizon_steps: 10
  weights_w: [5.0e+10, 5.0e+10, 10.0]
  weights_r: [0.5, 0.5, 1.0e-4]
  q_bound: [2.09, 2.09]
  v_bound: [0.5, 0.5]
  u_bound: [6.0, 3.0]
  theta_dot_bounds: [0.0, 0.4]
  theta_ddot_bounds: [-10.0, 10.0]
admittance:
  kind: zero_stiffness
  desired_force: 5.0
  direction: axis
  axis: [1.0, 0.0]
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.01, 0.01]
