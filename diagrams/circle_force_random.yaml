# circle_force (Fig. 5.4) as a Monte Carlo study (`mpfc-drake monte-carlo circle_force_random`,
# docs/analysis.md): the start offset, the wall's stiffness and position, and the sensor
# noise drawn from Drake's schema distributions. The controller assumes 5e3 N/m whatever
# the wall (admittance.assumed_stiffness): its generated model is the same for every draw.
description: circle_force with a random start offset, wall stiffness and position, and sensor noise (Monte Carlo)
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 5000.0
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
  assumed_stiffness: 5000.0
  kind: zero_stiffness
  desired_force: 10.0
  direction: normal
  mass: 1.0
  damping_ratio: 3.25
  gamma_bounds: [-0.01, 0.01]
random_seed: 7
randomization:
  robot.initial_q_offset: !UniformVector {min: [-0.01, -0.01], max: [0.01, 0.01]}
  environment.stiffness: !Uniform {min: 3000.0, max: 8000.0}
  environment.surface_offset: !Gaussian {mean: 0.0, stddev: 0.0005}
  force_sensor.noise_std: !Uniform {min: 0.0, max: 0.5}
