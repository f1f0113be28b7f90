"""The seven-joint KUKA LWR IV: its task, robot, 3-D paths and surfaces, contact, station,
controller, log, metrics and figures, in the robot's base frame (the n-joint arm model they
build on: mpfc_drake.arm)."""
