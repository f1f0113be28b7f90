# Robustness to a delayed force measurement (Sec. 5.1.3, Table 5.2), thesis Fig. 5.10: the force
# sensor's sample reaches the controller 5 periods (15 ms) late; the 10-period case is
# `--set force_sensor.delay_steps=10`. k_e = 1500 N/m, 10 N normal on the thesis circle, the
# zero-stiffness admittance (m 1 kg, b = 6.5 sqrt(1500 * 1) from the damping rule), no delay
# compensation (the thesis shows chattering growing with the delay). Force-column weights of
# Table C.2, torque bounds of Table C.4.
description: Zero-stiffness admittance, 10 N on the circle, k_e 1500 N/m, force delayed 5 periods (Fig. 5.10)
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 1500.0
  side: 1.0
force_sensor:
  delay_steps: 5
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
  delay_compensation: false
admittance:
  kind: zero_stiffness
  desired_force: 10.0
  direction: normal
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.02, 0.02]
