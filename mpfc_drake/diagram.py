"""Build the Drake Diagram of a scenario: the thesis's block diagram, every arrow a named port.

    controller --u--> fri --tau--> plant --state--> environment --force--> force_sensor
        ^                            |                   |generalized_force     |
        |<-- velocity_estimator <----+     plant <-------+        measured_force|
        |<--------------------------------------------------------------------+
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, LogVectorOutput, VectorLogSink

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import ConfigError, Scenario
from mpfc_drake.feasibility import force_feasibility
from mpfc_drake.paths import Path, make_path
from mpfc_drake.robot import RobotModel, add_robot
from mpfc_drake.systems.controller_base import ControllerBase
from mpfc_drake.systems.environment import PathSurfaceEnvironment
from mpfc_drake.systems.force_sensor import ForceSensor
from mpfc_drake.systems.fri import FriGravityCompensation
from mpfc_drake.systems.friction import JointFrictionSystem
from mpfc_drake.systems.impedance import ImpedanceController
from mpfc_drake.systems.velocity_estimator import VelocityEstimator
from mpfc_drake.task import plant_friction  # noqa: F401  (re-exported: an older name)

#: Logged signals: name -> (block, output port). Users' scripts read these names.
LOGGED = {
    "state": ("plant", "state"),
    "x_est": ("velocity_estimator", "estimated_state"),
    "u": ("controller", "u"),
    "reference": ("controller", "reference"),
    "diagnostics": ("controller", "diagnostics"),
    "y": ("environment", "tool_position"),
    "f_contact": ("environment", "contact_force"),
    "f_measured": ("force_sensor", "measured_force"),
}
#: Logged only when the block exists (admittance.kind adaptive).
LOGGED_OPTIONAL = {
    "k_hat": ("stiffness_estimator", "stiffness"),
    "s_hat": ("stiffness_estimator", "surface_position"),
}


@dataclass
class DiagramParts:
    """Handles into a built diagram."""

    diagram: Diagram
    plant: MultibodyPlant
    robot: RobotModel
    path: Path
    direction: ForceDirection
    controller: ControllerBase
    loggers: dict[str, VectorLogSink]
    q0: np.ndarray
    theta0: float
    meshcat_visualizer: object | None = None


def initial_configuration(scenario: Scenario, robot: RobotModel, path: Path):
    """(q0, theta0): the arm at rest on the path at theta_initial (default theta_min),
    or at robot.initial_q; theta0 is then the nearest point (2.28) ahead of theta_min, in
    the direction of travel (Path.nearest_ahead), unless given."""
    c = scenario.controller
    theta_start = path.theta_min if c.theta_initial is None else c.theta_initial
    if scenario.robot.initial_q:
        q0 = np.asarray(scenario.robot.initial_q, dtype=float)
    else:
        q0 = robot.inverse_kinematics(path.position(theta_start), scenario.robot.elbow)
    theta0 = c.theta_initial if c.theta_initial is not None else path.nearest_ahead(
        robot.tool_position(q0), theta_start)
    return q0, float(theta0)


def check_workspace(scenario: Scenario, robot: RobotModel, path: Path) -> None:
    """Refuse a path that leaves the arm's reach or its joint bounds."""
    reach_lo, reach_hi = abs(robot.l1 - robot.l2), robot.l1 + robot.l2
    pts = path.sample(200)
    r = np.linalg.norm(pts, axis=1)
    bad = np.flatnonzero((r <= reach_lo + 1e-3) | (r >= reach_hi - 1e-3))
    if bad.size:
        raise ConfigError(f"path: point {np.round(pts[bad[0]], 4).tolist()} is outside the arm's "
                          f"reach ({reach_lo:.3f} m < |y| < {reach_hi:.3f} m from joint 2)")
    c = np.clip((r**2 - robot.l1**2 - robot.l2**2) / (2 * robot.l1 * robot.l2), -1, 1)
    elbow = np.arccos(c)
    qb = scenario.controller.q_bound[1]
    if np.any(elbow > qb):
        i = int(np.argmax(elbow))
        raise ConfigError(f"path: point {np.round(pts[i], 4).tolist()} needs an elbow angle of "
                          f"{elbow[i]:.3f} rad, beyond controller.q_bound[1] = {qb}")


def make_controller(scenario: Scenario, robot_ctrl: RobotModel, direction: ForceDirection,
                    path: Path) -> ControllerBase:
    """The controller block the scenario names; all share ControllerBase's ports."""
    c = scenario.controller
    friction = plant_friction(scenario).scaled(scenario.robot.model_friction_scale)
    if c.kind == "impedance":
        force = scenario.admittance.desired_force if scenario.environment.kind != "none" else 0.0
        return ImpedanceController(
            robot_ctrl, direction, force, c.period, c.u_bound, c.impedance_stiffness,
            c.impedance_damping_ratio, c.impedance_mass, c.impedance_force_gain, c.path_speed,
            path.theta_max, None if friction.is_zero else friction)
    if c.kind == "feedback_linearization":
        from mpfc_drake.admittance import make_admittance
        from mpfc_drake.systems.feedback_linearization import FeedbackLinearizationController

        admittance = make_admittance(scenario) if scenario.environment.kind != "none" else None
        return FeedbackLinearizationController(
            robot_ctrl, direction, admittance, c.period, c.u_bound, c.impedance_stiffness,
            c.impedance_damping_ratio, c.impedance_mass, c.path_speed, path.theta_max,
            scenario.admittance.gamma_bounds, None if friction.is_zero else friction)
    if c.kind == "predictive_impedance":
        from mpfc_drake.systems.predictive_impedance import make_predictive_impedance

        return make_predictive_impedance(scenario, robot_ctrl, direction.path, direction,
                                         None if friction.is_zero else friction)
    from mpfc_drake.systems.nmpc import NmpcController

    if scenario.admittance.kind == "adaptive":
        from mpfc_drake.systems.adaptive_nmpc import AdaptiveNmpcController as NmpcController
    return NmpcController.from_scenario(scenario, robot_ctrl, path, direction,
                                        None if friction.is_zero else friction)


def add_task_scene(builder: DiagramBuilder, meshcat, scenario: Scenario, robot: RobotModel,
                   direction: ForceDirection, env: PathSurfaceEnvironment, plant, controller,
                   sensor):
    """The task's Meshcat scene (systems/meshcat_scene.py), published every ~1/30 s of
    simulated time (a whole number of controller periods)."""
    from mpfc_drake.systems.meshcat_scene import TaskScene

    period = scenario.controller.period
    has_plan = controller.HasOutputPort("predicted_trajectory")
    shape = None
    if has_plan:
        shape = (controller.ocp.N + 1, controller.ocp.nx)
    kind = scenario.environment.kind
    surface = None if kind == "none" else (scenario.environment.side, env.surface_offset)
    scene = builder.AddNamedSystem("task_scene", TaskScene(
        meshcat, robot, direction, max(1, round(1 / 30 / period)) * period, surface, shape))
    builder.Connect(plant.get_state_output_port(), scene.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("reference"), scene.GetInputPort("reference"))
    builder.Connect(sensor.GetOutputPort("measured_force"),
                    scene.GetInputPort("measured_force"))
    if has_plan:
        builder.Connect(controller.GetOutputPort("predicted_trajectory"),
                        scene.GetInputPort("predicted_trajectory"))
    return scene


def add_stiffness_estimator(builder: DiagramBuilder, scenario: Scenario,
                            direction: ForceDirection, env, sensor, controller):
    """The online stiffness estimator of admittance.kind adaptive, fed by the tool position
    and the measured force, feeding the controller's stiffness / surface estimate ports."""
    from mpfc_drake.systems.stiffness_estimator import StiffnessEstimator

    a, fs = scenario.admittance, scenario.force_sensor
    force_std = a.estimator.force_std
    if force_std is None:
        force_std = max(fs.noise_std, 0.05)
    est = builder.AddNamedSystem("stiffness_estimator", StiffnessEstimator(
        direction, scenario.controller.period, scenario.assumed_stiffness, a.estimator,
        force_std, fs.delay_steps, 1.0 if a.desired_force >= 0 else -1.0))
    builder.Connect(env.GetOutputPort("tool_position"), est.GetInputPort("tool_position"))
    builder.Connect(sensor.GetOutputPort("measured_force"), est.GetInputPort("measured_force"))
    if controller.HasInputPort("stiffness_estimate"):
        builder.Connect(est.GetOutputPort("stiffness"),
                        controller.GetInputPort("stiffness_estimate"))
        builder.Connect(est.GetOutputPort("surface_position"),
                        controller.GetInputPort("surface_estimate"))
    return est


def make_diagram(scenario: Scenario, meshcat=None) -> DiagramParts:
    """MakeDiagram(scenario) -> the simulated robot, environment, sensors and controller.

    The scenario is not modified (a deep copy is used).
    """
    scenario = copy.deepcopy(scenario)
    path = make_path(scenario.path)
    robot = RobotModel(scenario.robot.tool_length, with_gravity=True)
    robot_ctrl = RobotModel(scenario.robot.tool_length, with_gravity=False)
    check_workspace(scenario, robot, path)
    q0, theta0 = initial_configuration(scenario, robot, path)
    direction = ForceDirection(path, scenario.admittance.direction, scenario.admittance.axis)
    period = scenario.controller.period
    # Before the run: warn when the torque bounds cannot deliver the desired force.
    force_feasibility(scenario, robot_ctrl, path, direction)

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, scenario.simulation.plant_time_step)
    plant.set_name("plant")
    add_robot(plant, scenario.robot.tool_length)
    if scenario.environment.kind == "drake_point":
        from mpfc_drake.systems.drake_contact import add_drake_point_contact_wall

        add_drake_point_contact_wall(plant, scene_graph, path, scenario.environment)
    plant.Finalize()

    fri = builder.AddNamedSystem("fri", FriGravityCompensation(robot))
    env = builder.AddNamedSystem("environment", PathSurfaceEnvironment(robot, path,
                                                                      scenario.environment))
    fs = scenario.force_sensor
    sensor = builder.AddNamedSystem("force_sensor", ForceSensor(period, fs.delay_steps,
                                                                fs.noise_std, fs.seed))
    ve = scenario.velocity_estimator
    estimator = builder.AddNamedSystem("velocity_estimator", VelocityEstimator(
        period, ve.cutoff_frequency, ve.enabled))
    controller = builder.AddNamedSystem("controller", make_controller(
        scenario, robot_ctrl, direction, path))
    # Faults (issue 18): each block knows the windows of the faults it suffers.
    env.contact_loss_windows = scenario.fault_windows("contact_loss")
    sensor.dropout_windows = scenario.fault_windows("sensor_dropout")
    sensor.spike_windows = [(*f.window, list(f.value)) for f in scenario.faults
                            if f.kind == "force_spike"]
    if hasattr(controller, "solver_failure_windows"):
        controller.solver_failure_windows = scenario.fault_windows("solver_failure")

    state = plant.get_state_output_port()
    builder.Connect(controller.GetOutputPort("u"), fri.GetInputPort("u"))
    builder.Connect(state, fri.GetInputPort("state"))
    builder.Connect(fri.GetOutputPort("tau"), plant.get_actuation_input_port())
    builder.Connect(state, env.GetInputPort("state"))
    friction = plant_friction(scenario)
    if friction.is_zero:
        builder.Connect(env.GetOutputPort("generalized_force"),
                        plant.get_applied_generalized_force_input_port())
    else:
        fr = builder.AddNamedSystem("joint_friction", JointFrictionSystem(friction))
        adder = builder.AddNamedSystem("applied_torque", Adder(2, 2))
        builder.Connect(state, fr.GetInputPort("state"))
        builder.Connect(env.GetOutputPort("generalized_force"), adder.get_input_port(0))
        builder.Connect(fr.GetOutputPort("tau_friction"), adder.get_input_port(1))
        builder.Connect(adder.get_output_port(), plant.get_applied_generalized_force_input_port())
    if scenario.environment.kind == "drake_point":
        from mpfc_drake.systems.drake_contact import add_tool_contact_force_output

        contact_force_port = add_tool_contact_force_output(builder, plant, robot)
    else:
        contact_force_port = env.GetOutputPort("contact_force")
    builder.Connect(contact_force_port, sensor.GetInputPort("force"))
    builder.Connect(state, estimator.GetInputPort("state"))
    builder.Connect(estimator.GetOutputPort("estimated_state"),
                    controller.GetInputPort("estimated_state"))
    builder.Connect(sensor.GetOutputPort("measured_force"),
                    controller.GetInputPort("measured_force"))

    systems = {"plant": plant, "velocity_estimator": estimator, "controller": controller,
               "environment": env, "force_sensor": sensor}
    logged = dict(LOGGED)
    if scenario.admittance.kind == "adaptive":
        systems["stiffness_estimator"] = add_stiffness_estimator(
            builder, scenario, direction, env, sensor, controller)
        logged.update(LOGGED_OPTIONAL)
    loggers = {}
    for name, (block, port) in logged.items():
        src = contact_force_port if name == "f_contact" else systems[block].GetOutputPort(port)
        logger = LogVectorOutput(src, builder, period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        from mpfc_drake.systems.meshcat_scene import ARM_OPACITY

        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                                    MeshcatVisualizerParams(
                                                        enable_alpha_slider=True,
                                                        initial_alpha_slider_value=ARM_OPACITY))
        add_task_scene(builder, meshcat, scenario, robot, direction, env, plant, controller,
                       sensor)
    diagram = builder.Build()
    diagram.set_name(f"mpfc_drake:{scenario.name}")
    return DiagramParts(diagram, plant, robot, path, direction, controller, loggers, q0, theta0,
                        visualizer)
