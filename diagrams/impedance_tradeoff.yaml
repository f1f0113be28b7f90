# The static trade-off of impedance control (Sec. 3.5-3.6, (3.27), Fig. 3.4): the computed-torque
# impedance law (3.12, 3.16) exactly, without the baseline's integral force term
# (impedance_force_gain 0), pressing F_d = 10 N along the normal into a flat Kelvin-Voigt wall
# of k_e = 5e3 N/m whose surface is the line path (y_d on the surface). The steady force is
# F_d k_e / (K_d + k_e) at the depth F_d / (K_d + k_e) (3.27): the desired force is reached only
# for K_d -> 0. Vary K_d with --set controller.impedance_stiffness=500 (2000, 8000);
# tests/test_baselines.py checks the three to 1 %.
description: Impedance (3.16) without integral term, 10 N on a flat 5e3 N/m wall, the (3.27) trade-off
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
  impedance_force_gain: 0.0
  path_speed: 0.2
admittance:
  kind: none
  desired_force: 10.0
  direction: normal
simulation:
  duration: 1.5
