"""From simulation to the robot: the controller and the simulated station in two processes
that speak LCM (lcmt_iiwa_status, lcmt_iiwa_command, lcmt_force_torque), as Drake's
drake-iiwa-driver bridges them to the KUKA Fast Research Interface (thesis Sec. 5.2,
Fig. 5.14).

- arm.py: one function, :func:`deploy_arm`, that gives either arm's station, controller,
  bounds and joint map (the planar configuration: joints 2 and 4; ``lwr7_*``: all seven).
- messages.py: the channels, the joint and force mapping, the message encoders/decoders.
- transport.py: the transport faults (drop, latency, jitter, burst loss).
- hardware_sim.py: the station paced at wall clock, with the FRI's watchdog.
- control.py: the NMPC block in a diagram of LCM systems, updated per status message.
- agreement.py: the in-process run with one period of transport delay, for comparison.
"""
