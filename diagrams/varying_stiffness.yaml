# Robustness to a time-varying environment stiffness (Sec. 5.1.3, Table 5.2), thesis Fig. 5.9:
# k_e(t) = 1100 + 100 sin(2 pi f t) N/m (1000 to 1200 N/m). The thesis does not give the
# frequency: f = 1 Hz is our assumption (override environment.stiffness_frequency). 10 N normal on
# the thesis circle with the zero-stiffness admittance, m 1 kg, b = 6.5 sqrt(k m) with the
# assumed k = 1100 N/m (the mean; damping rule, admittance.damping unset). Force-column weights of
# Table C.2, torque bounds of Table C.4 (10 N normal needs up to 6.8 / 4.7 N m).
description: Zero-stiffness admittance, 10 N on the circle, k_e varying 1000..1200 N/m (Fig. 5.9)
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 1100.0
  stiffness_amplitude: 100.0
  stiffness_frequency: 1.0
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
  assumed_stiffness: 1100.0
  gamma_bounds: [-0.02, 0.02]
