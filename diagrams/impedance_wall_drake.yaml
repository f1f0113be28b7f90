# Twin of impedance_wall.yaml with Drake's own compliant point contact (environment.kind
# drake_point, mpfc_drake/systems/drake_contact.py): a box welded to the world whose face is
# the line path (offset by the tool sphere's 5 mm radius), point stiffness combined to the
# same 5e3 N/m, the SAP discrete solver, so the plant is discrete (plant_time_step). The
# steady force must match the analytic spring's (tests/test_drake_contact.py).
description: Impedance baseline pressing 10 N normal on a flat 5e3 N/m wall (Drake point contact)
path:
  kind: line
  start: [0.5, 0.55]
  end: [0.5, 0.35]
environment:
  kind: drake_point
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
  plant_time_step: 0.0005
