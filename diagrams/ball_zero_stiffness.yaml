# Experiment of Sec. 5.2 (Table C.4, zero-stiffness column), thesis Fig. 5.23-5.26: writing on a
# plastic ball with 2 N, zero-stiffness admittance (m 0.5 kg, b 500 N s/m, k_d 0), which reaches
# the force whatever the surface's stiffness and position (4.37). The surface as in ball_nominal.
# Geometry (our reading, documented): the circle r = 0.1 about (0.6915, 0.4278) lies 0.88 to 0.91 m
# from joint 2's axis, beyond the bare arm's reach (0.868 m); the thesis's robot held a pen
# (Fig. 5.13), modelled as robot.tool_length = 0.06 m (reach 0.928 m, elbow 0.36 to 0.62 rad).
# Planar proxy of the ball: the arc theta in [-1.65 pi, -1.4 pi] is on the far side of the
# circle's centre from joint 2, so a tool pressing a convex disk there would need the arm to pass
# through it; the material is put on the +n side (side 1, beyond the arc) and pressed outward
# along the normal, the sign convention of circle_force. Its stiffness rises with depth
# (environment.depth_table / stiffness_table, 2000 to 4000 N/m: air pressure, Sec. 5.2.2) and its
# surface is not where the controller assumes it: 3 lobes of +-0.5 mm.
# Measured joints: velocity estimate (difference quotient + low-pass, Sec. 5.2.1), force sensor
# with 0.05 N noise and one period of delay. Table C.4: delta 10 ms, horizon 100 ms, R = 5, 5, 1e-6,
# v in [-10, 0.05].
description: Ball experiment (Sec. 5.2, Table C.4), 2 N with the zero-stiffness admittance (Fig. 5.23)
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
  surface_offset: 0.0
  radius_variation: 0.0005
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
  desired_force: 2.0
  direction: normal
  mass: 0.5
  damping: 500.0
  assumed_stiffness: 1000.0
  gamma_bounds: [-0.01, 0.01]
