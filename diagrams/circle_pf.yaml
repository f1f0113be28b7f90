# Predictive path following (problem 2.26), thesis Fig. 5.2 / Table 5.1: the circle of
# Table C.3, no contact, full-state measurement, starting at rest on the path at theta = -2 pi.
description: NMPC path following on the thesis circle (Fig. 5.2, Table 5.1)
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: none
controller:
  kind: nmpc
  solver: snopt
  period: 0.003
  horizon_steps: 10
  weights_w: [5.0e+8, 5.0e+8, 10.0]
  weights_r: [0.5, 0.5, 1.0e-4]
  q_bound: [2.09, 2.09]
  v_bound: [0.5, 0.5]
  u_bound: [6.0, 3.0]
  theta_dot_bounds: [0.0, 0.4]
  theta_ddot_bounds: [-10.0, 10.0]
admittance:
  kind: none
