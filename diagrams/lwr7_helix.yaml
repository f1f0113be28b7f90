# The seven-joint LWR IV in free space: the helix
# p(theta) = (0.5 + 0.1 cos theta, 0.1 sin theta, 0.5 + 0.1 theta / (2 pi)) [m] in the robot's
# base frame, theta in [-2 pi, 0], from rest at p(-2 pi) (inverse kinematics, robot.posture
# the tie-break). The n-joint NMPC (4.41) without admittance, rti at the 3 ms period.
arm: lwr7
description: NMPC path following, seven-joint LWR IV, free-space helix
path:
  kind: helix
  center: [0.5, 0.0, 0.5]
  radius: 0.1
  rise: 0.1
  theta_min: -6.283185307179586
  theta_max: 0.0
surface:
  kind: none
environment:
  kind: none
controller:
  kind: nmpc
  solver: rti
  period: 0.003
  horizon_steps: 10
  # Table C.2's path-following weights, the path error's three base-frame components alike
  weights_w: [5.0e+8, 5.0e+8, 5.0e+8, 10.0]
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
  kind: none
