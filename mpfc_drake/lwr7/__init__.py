"""The seven-joint KUKA LWR IV in the robot's base frame: its robot, paths, station,
controller, the names of its log, scene and figures, and the SNOPT check of its RTI. The task,
the surfaces, the contact and the metrics are either arm's (mpfc_drake.task, mpfc_drake.paths,
mpfc_drake.systems.environment, mpfc_drake.metrics); the n-joint arm model they build on is
mpfc_drake.arm."""
