# Computed-torque impedance baseline (Sec. 3.2) against a flat vertical wall, the analytic
# Kelvin-Voigt spring (3.9) of 5e3 N/m: the line path runs down at y1 = 0.5 m in front of the
# robot; its normal n (tangent rotated +90 deg) points away from the robot, the wall lies on
# +n (side 1) and the tool presses 10 N into it along n. Twin of impedance_wall_drake.yaml
# (Drake's own point contact): the cross-check of tests/test_drake_contact.py.
description: Impedance baseline pressing 10 N normal on a flat 5e3 N/m wall (analytic spring)
path:
  kind: line
  start: [0.5, 0.55]
  end: [0.5, 0.35]
environment:
  kind: spring
  stiffness: 5000.0
  side: 1.0
controller:
  kind: impedance
  period: 0.003
  u_bound: [10.0, 6.0]
  impedance_stiffness: 2000.0
  impedance_damping_ratio: 1.0
  impedance_mass: 1.0
  impedance_force_gain: 0.002
  path_speed: 0.0
  theta_initial: -3.14159
admittance:
  kind: none
  desired_force: 10.0
  direction: normal
simulation:
  duration: 1.5
