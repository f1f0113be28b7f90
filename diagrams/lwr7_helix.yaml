# The seven-joint LWR IV in free space (issue 17): the helix
# p(theta) = (0.5 + 0.1 cos theta, 0.1 sin theta, 0.5 + 0.1 theta / (2 pi)) [m] in the robot's
# base frame, theta in [-2 pi, 0], from rest at p(-2 pi) (inverse kinematics, robot.posture
# the tie-break). The n-joint NMPC (4.41) without admittance, rti at the 3 ms period.
arm: lwr7
description: NMPC path following, seven-joint LWR IV, free-space helix (issue 17)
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
  weights_joint_velocity: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
  weights_posture: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
  theta_dot_bounds: [0.0, 0.4]
  theta_ddot_bounds: [-10.0, 10.0]
admittance:
  kind: none
