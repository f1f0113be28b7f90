# Predictive path following with force control (problem 4.41), thesis Fig. 5.4: the circle of
# Table C.3, 10 N along the normal with the zero-stiffness admittance (4.35, 4.37) against a
# linear-spring wall of 5e3 N/m (side 1: the wall of a disk-shaped hole, pressed outward).
# Weights of Table C.2's force column. Torque bounds of Table C.4 (+-10 / +-6 N m): 10 N normal
# on this circle needs up to 6.8 / 4.7 N m (mpfc_drake.feasibility), beyond Table C.2's
# +-6 / +-3 N m (SPEC section 1 feasibility notes; circle_force_tight keeps those).
# Admittance damping from the rule b = 2 zeta sqrt(k m), zeta = 3.25 (b = 6.5 sqrt(5e3 * 1)).
description: NMPC + zero-stiffness admittance, thesis circle, 10 N normal on a 5e3 N/m wall (Fig. 5.4)
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 5000.0
  side: 1.0
controller:
  kind: nmpc
  solver: rti
  period: 0.003
  horizon_steps: 10
  weights_w: [5.0e+10, 5.0e+10, 10.0]
  weights_r: [0.5, 0.5, 1.0e-4]
  q_bound: [2.09, 2.09]
  v_bound: [0.5, 0.5]
  u_bound: [10.0, 6.0]
  theta_dot_bounds: [0.0, 0.4]
  theta_ddot_bounds: [-10.0, 10.0]
admittance:
  kind: zero_stiffness
  desired_force: 10.0
  direction: normal
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.01, 0.01]
