# circle_force (thesis Fig. 5.4) with Table C.2's torque bounds +-6 / +-3 N m: 10 N normal on
# the thesis circle needs up to 6.8 / 4.7 N m (3.3 to 4.0 N m at joint 4 already on the first
# 1.2 rad from theta = -2 pi), so mpfc_drake.feasibility warns, and the run shows the NMPC holding
# the bounds and reaching the largest force it can (SPEC section 1 feasibility notes).
description: circle_force with Table C.2 torque bounds (+-6 / +-3 N m), infeasible at 10 N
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
  u_bound: [6.0, 3.0]
  theta_dot_bounds: [0.0, 0.4]
  theta_ddot_bounds: [-10.0, 10.0]
admittance:
  kind: zero_stiffness
  desired_force: 10.0
  direction: normal
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.01, 0.01]
