# Experiment of Sec. 5.2, thesis Fig. 5.18: moving along the ball's surface with 0 N desired force
# and the zero-stiffness admittance (Table C.4's zero-stiffness column) reveals where the surface
# is: here the nominal circle lies 2 mm INSIDE the material (surface_offset -0.002, +-1 mm lobes),
# so the contact pushes the admittance out until the force vanishes, and the followed path
# p + n gamma traces the (inhomogeneous) surface. (ball_nominal / ball_zero_stiffness put the
# surface 2 mm beyond the path instead: with 0 N there the tool would never touch it.)
# Geometry (our reading, documented): the circle r = 0.1 about (0.6915, 0.4278) lies 0.88 to 0.91 m
# from joint 2's axis, beyond the bare arm's reach (0.868 m); the thesis's robot held a pen
# (Fig. 5.13), modelled as robot.tool_length = 0.06 m (reach 0.928 m, elbow 0.36 to 0.62 rad).
# Planar proxy of the ball: the arc theta in [-1.65 pi, -1.4 pi] is on the far side of the
# circle's centre from joint 2, so a tool pressing a convex disk there would need the arm to pass
# through it; the material is put on the +n side (side 1, beyond the arc) and pressed outward
# along the normal, the sign convention of circle_force. Its stiffness rises with depth
# (environment.depth_table / stiffness_table, 2000 to 4000 N/m: air pressure, Sec. 5.2.2) and its
# surface is not where the controller assumes it: 3 lobes of +-1 mm about the offset below.
# Measured joints: velocity estimate (difference quotient + low-pass, Sec. 5.2.1), force sensor
# with 0.05 N noise and one period of delay. Table C.4: delta 10 ms, horizon 100 ms, R = 5, 5, 1e-6,
# v in [-10, 0.05].
description: Ball experiment (Sec. 5.2), 0 N with the zero-stiffness admittance reveals the surface (Fig. 5.18)
path:
  kind: circle
  center: [0.6915, 0.4278]
  radius: 0.1
  theta_min: -5.183627878423159  # -1.65 pi
  theta_max: -4.39822971502571  # -1.4 pi
environment:
  kind: ball
  stiffness: 2000.0
  depth_table: [0.002, 0.004, 0.006, 0.008, 0.010, 0.015]
  stiffness_table: [2000.0, 2300.0, 2600.0, 3000.0, 3400.0, 4000.0]
  side: 1.0
  surface_offset: -0.002
  radius_variation: 0.001
  radius_variation_lobes: 3.0
robot:
  tool_length: 0.06
force_sensor:
  delay_steps: 1
  noise_std: 0.05
  seed: 0
velocity_estimator:
  enabled: true
  cutoff_frequency: 100.0
controller:
  kind: nmpc
  solver: rti
  period: 0.01
  horizon_steps: 10
  weights_w: [7.0e+7, 7.0e+7, 3.0e+5]
  weights_r: [5.0, 5.0, 1.0e-6]
  q_bound: [2.09, 2.09]
  v_bound: [0.5, 0.5]
  u_bound: [6.0, 6.0]
  theta_dot_bounds: [-1.0e-14, 0.05]
  theta_ddot_bounds: [-10.0, 0.05]
admittance:
  kind: zero_stiffness
  desired_force: 0.0
  direction: normal
  mass: 0.5
  damping: 500.0
  assumed_stiffness: 1000.0
  gamma_bounds: [-0.01, 0.01]
