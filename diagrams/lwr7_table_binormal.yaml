# The seven-joint LWR IV on a table: the plane z = 0.25 m in the robot's base
# frame; the straight line from (0.45, -0.15) to (0.45, 0.15) on it, theta in [-2 pi, 0]; the
# tool presses 10 N along the table normal, which is the line's binormal (lwr7/paths.py
# TableLine: n = m x t in the table's plane, b = m), with the zero-stiffness admittance
# (4.35, 4.37) against a linear-spring table of 5e3 N/m (3.9). Admittance damping from the
# rule b = 2 zeta sqrt(k m), zeta = 3.25 (Table 5.2).
arm: lwr7
description: NMPC + zero-stiffness admittance, seven-joint LWR IV, 10 N along a table line's binormal
path:
  kind: line
  start: [0.45, -0.15, 0.25]
  end: [0.45, 0.15, 0.25]
  theta_min: -6.283185307179586
  theta_max: 0.0
surface:
  kind: table
  point: [0.0, 0.0, 0.25]
  normal: [0.0, 0.0, 1.0]
environment:
  kind: spring
  stiffness: 5000.0
controller:
  kind: nmpc
  solver: rti
  period: 0.003
  horizon_steps: 10
  weights_w: [5.0e+10, 5.0e+10, 5.0e+10, 10.0]
  weights_r: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0e-4]
  # The redundancy (4 of the 7 joints are free for a 3-D tool point): rows sqrt(w_v) q' and
  # sqrt(w_p) (q - robot.posture) at every node. Measured on lwr7_helix (17.49 s): at 0.01 /
  # 0.01 the 30 ms horizon barely sees the posture, the arm drifts along its self-motion
  # (q5 to 95 % of its limit, q6 from -0.93 to +1.07 rad), the path-speed bound backs off at
  # the limits and the path error reaches 7.7e-4 m (and the plant's integrator crawls,
  # 98 s wall for 3 s); at 1 / 10 the arm stays within 0.29 rad of the posture and the error
  # within 3.1e-7 m. Their trade with the path error, w_p dq / (w_e |J|), is ~1e-7 m here.
  weights_joint_velocity: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  weights_posture: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
  theta_dot_bounds: [0.0, 0.4]
  # With velocity_estimator.enabled (the thesis's experiment, Sec. 5.2.1) the difference
  # quotient's half-period lag makes the light wrist oscillate at the Nyquist frequency:
  # the model takes it out.
  velocity_lag_compensation: true
  theta_ddot_bounds: [-10.0, 10.0]
admittance:
  kind: zero_stiffness
  direction: binormal
  desired_force: 10.0
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.01, 0.01]
