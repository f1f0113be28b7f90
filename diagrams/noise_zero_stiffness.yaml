# Robustness to force-measurement noise (Sec. 5.1.3, Table 5.2), thesis Fig. 5.12: 20 % noise,
# i.e. Gaussian with standard deviation 2 N per axis for the desired 10 N, k_e = 2000 N/m, with the
# zero-stiffness admittance of Table 5.2 (m 1 kg, b = 6.5 sqrt(k_e m) from the damping rule,
# k_d 0). 10 N normal on the thesis circle; force-column weights of Table C.2, torque bounds of
# Table C.4. Compare noise_nominal (Fig. 5.11) and noise_high_stiffness.
description: Zero-stiffness admittance, 10 N on the circle, k_e 2000 N/m, 20 % force noise (Fig. 5.12)
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 2000.0
  side: 1.0
force_sensor:
  noise_std: 2.0
  seed: 0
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
  gamma_bounds: [-0.02, 0.02]
# 20 % noise makes the held force (Remark 5.1) jump each sample, and with theta' at its bound 0.4
# the plan can only slow down: measured, 82 % (nominal) and 76 % (zero stiffness) of the
# circle in the 17.5 s of the whole-path default; the zero-stiffness admittance reached 90 % in
# 25 s, so this run is given 35 s.
simulation:
  duration: 35.0
