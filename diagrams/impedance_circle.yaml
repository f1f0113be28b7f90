# Computed-torque impedance baseline (Sec. 3.2) on the thesis's circle (SPEC section 3):
# the tool runs inside a disk-shaped hole of stiffness 5e3 N/m whose wall coincides with the
# circle, pressing 10 N outward along the normal. Torque bounds of Table C.4 (+-10 / +-6 N m),
# since 10 N normal needs more than Table C.2's +-6 / +-3 N m (SPEC feasibility notes).
description: Impedance baseline, thesis circle, 10 N normal on a 5e3 N/m wall
path:
  kind: circle
  center: [0.4, 0.55]
  radius: 0.1
environment:
  kind: spring
  stiffness: 5000.0
controller:
  kind: impedance
  period: 0.003
  u_bound: [10.0, 6.0]
  impedance_stiffness: 2000.0
  impedance_damping_ratio: 1.0
  impedance_mass: 1.0
  impedance_force_gain: 0.002
  path_speed: 0.2
admittance:
  kind: none
  desired_force: 10.0
  direction: normal
simulation:
  duration: 3.0
