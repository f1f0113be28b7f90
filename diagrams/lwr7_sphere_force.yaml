# The seven-joint LWR IV on a ball: radius 0.12 m centred at (0.55, 0, 0.30) m in
# the robot's base frame; the tool follows the circle of latitude 60 deg from its top, theta
# in [-2 pi, 0], and presses 5 N along the ball's normal (into the ball: the frame's normal is
# the ball's outward normal) with the zero-stiffness admittance (4.35, 4.37), against a
# linear-spring ball of 5e3 N/m (3.9, the planar circle_force's wall). Admittance damping from
# the rule b = 2 zeta sqrt(k m), zeta = 3.25 (Table 5.2).
arm: lwr7
description: NMPC + zero-stiffness admittance, seven-joint LWR IV, 5 N along a ball's normal
path:
  kind: latitude_circle
  polar_angle_deg: 60.0
  theta_min: -6.283185307179586
  theta_max: 0.0
surface:
  kind: ball
  center: [0.55, 0.0, 0.30]
  radius: 0.12
environment:
  kind: spring
  stiffness: 5000.0
controller:
  kind: nmpc
  solver: rti
  period: 0.003
  horizon_steps: 10
  # Table C.2's force column, the path error's three components alike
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
  direction: normal
  desired_force: 5.0
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.01, 0.01]
