# Adaptive admittance (online stiffness estimation, the thesis's future work Sec. 7.1) on the
# circle of circle_force: 10 N along the normal against a spring wall whose stiffness steps from
# soft to stiff and back, 1000 -> 10000 -> 3000 N/m at t = 3 s and 6 s
# (environment.stiffness_schedule). The nominal admittance (4.26) with m 1 kg, b 500 N s/m,
# k_d 5000 N/m (Table C.4's nominal column) starts from the assumed k^_e = 1000 N/m; with
# admittance.kind adaptive its reference gamma_d = s^ + F_d / k^_e (4.30) follows the estimator
# (admittance.estimator). The study compares kind adaptive, nominal (k^_e fixed at 1000 N/m: by
# (4.29) 40 N and 22.5 N after the steps) and zero_stiffness (4.37) with the same m and b:
#   examples/adaptive_stiffness_study.py, tests/test_adaptive.py (slow).
# Force-column weights of Table C.2, torque bounds of Table C.4 (as circle_force).
description: Adaptive admittance, 10 N on the circle, k_e steps 1000 -> 10000 -> 3000 N/m
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 1000.0
  stiffness_schedule: [[0.0, 1000.0], [3.0, 10000.0], [6.0, 3000.0]]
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
  kind: adaptive
  desired_force: 10.0
  direction: normal
  mass: 1.0
  damping: 500.0
  stiffness: 5000.0
  assumed_stiffness: 1000.0
  gamma_bounds: [-0.02, 0.02]
simulation:
  duration: 9.0
