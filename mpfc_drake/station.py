"""The station: the simulated robot cell a controller is wired to (the Drake way), one for
either arm (robot.Arm: the LWR IV with joints 2 and 4 active, Sec. 5.1.1, or all seven).

    u --> [fri] --> plant --state--> environment --contact_force--> force_sensor
                      ^                  |generalized_force              |
                      +------------------+                 measured_force|
              velocity_estimator <-- state                               v

The FRI adds g(q) of the plant's own model to u (5.1). For the planar arm that cancels the
plant's gravity exactly: the arm is simulated without gravity and u drives it directly
(systems.fri.compensate_gravity_exactly); the seven-joint arm's FRI is the block ``fri``.

:func:`add_station` adds it to the user's own ``DiagramBuilder`` as one subsystem (a
:class:`Station`, itself a Diagram) with exported ports, as manipulation's
MakeHardwareStation does; the controller is a separate system wired to those ports
(diagram.add_controller). Its default context is the scenario's start: the arm at rest at
q0 on the path, so ``Simulator(diagram)`` needs no further set-up.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    AddMultibodyPlantSceneGraph,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder

from mpfc_drake.arm.friction import JointFriction
from mpfc_drake.config import ConfigError, Scenario
from mpfc_drake.config.checks import check_scenario
from mpfc_drake.config.schema import (
    FaultConfig,
    ForceSensorConfig,
    VelocityEstimatorConfig,
    fault_windows,
    spike_windows,
)
from mpfc_drake.paths import Path
from mpfc_drake.randomization import JOINT_OFFSET_KEY, set_joint_offset_distribution
from mpfc_drake.robot import ARMS, PLANAR_ARM, Arm, RobotModel, add_robot
from mpfc_drake.systems.environment import PathSurfaceEnvironment
from mpfc_drake.systems.force_sensor import ForceSensor
from mpfc_drake.systems.fri import FriGravityCompensationDiagram, compensate_gravity_exactly
from mpfc_drake.systems.friction import JointFrictionSystem
from mpfc_drake.systems.velocity_estimator import VelocityEstimator
from mpfc_drake.task import make_task

#: The station's exported output ports: name -> (inner block, its port).
STATION_OUTPUTS = {
    "state": ("plant", "state"),
    "estimated_state": ("velocity_estimator", "estimated_state"),
    "measured_force": ("force_sensor", "measured_force"),
    "contact_force": ("environment", "contact_force"),
    "tool_position": ("environment", "tool_position"),
}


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


class Station(Diagram):
    """The LWR IV of the scenario's arm (robot.ARMS: the planar configuration of Sec. 5.1.1
    or all seven joints) with its FRI, the compliant environment, force sensor and velocity
    estimator, for one scenario.

    .. pydrake_system::

        name: Station
        input_ports:
        - u
        output_ports:
        - state
        - estimated_state
        - measured_force
        - contact_force
        - tool_position

    With n active joints and a task of dimension m (2: the path plane, 3: the base frame):
    u: the commanded joint torque [N m] (n,) before the FRI adds g(q) (5.1). state: the
    plant's (q, v) [rad, rad/s] (2n,). estimated_state: (q_k, v_est_k) sampled every
    controller period (Sec. 5.2.1; the true v_k with the estimator disabled).
    measured_force: the sensor's sample-and-hold, delayed, noisy force on the tool [N] (m,)
    (Remark 5.1). contact_force: the true force on the tool [N] (m,). tool_position:
    y = h(q) [m] (m,). With randomized keys it reads in the context, also
    ``scenario_draws``.

    The planar arm's FRI g(q) cancels the plant's gravity (the plant is simulated without
    it) and its welded links are merged; the seven-joint arm's FRI is a block of compiled
    code before the plant (robot.Arm). At the integrator's stages only the environment's
    force law runs in Python (and only with a surface).

    Its default context is deterministic, the arm at rest at q0; ``SetRandomContext`` draws
    the scenario's ``randomization`` of ``robot.initial_q_offset`` (mpfc_drake.randomization).

    Attributes for scripts: ``scenario`` (a private copy), ``task`` (the arm's: task.Task or
    task.Lwr7Task), ``arm``, ``robot`` (the Pinocchio model of the tool point),
    ``q0`` / ``theta0`` (the start, the context's default), ``plant``, ``environment``,
    ``force_sensor``, ``velocity_estimator``, ``scene_graph``, ``scenario_draws`` (None
    without draws), ``meshcat_visualizer`` (None without meshcat) and, for the seven
    joints, ``fri``. ``task``: another task of the scenario's arm than its own.
    """

    def __init__(self, scenario, meshcat=None, name: str = "station", task=None):
        super().__init__()
        scenario = copy.deepcopy(scenario)  # nothing mutates the caller's scenario
        self.scenario = scenario
        arm = ARMS[scenario.arm]
        environment_keys = ("environment.stiffness",)
        wall = None
        if arm is PLANAR_ARM:
            self.task = make_task(scenario) if task is None else task
            robot, path = self.task.robot, self.task.path
            check_workspace(scenario, robot, path)
            q0, self.theta0 = initial_configuration(scenario, robot, path)
            q_bound = np.asarray(scenario.controller.q_bound)
            if not np.all(np.abs(q0) <= q_bound):  # the start inside the bounds
                raise ConfigError(f"controller.q_bound: must contain the start q0 = "
                                  f"{np.round(q0, 4).tolist()} rad, got {q_bound.tolist()}")
            environment = PathSurfaceEnvironment(robot, path, scenario.environment,
                                                 scenario.fault_windows("contact_loss"))
            environment_keys += ("environment.surface_offset",)
            surface = environment.has_surface
            if scenario.environment.kind == "drake_point":
                wall = (path, scenario.environment)
        else:
            from mpfc_drake.systems.environment import SurfaceContact
            from mpfc_drake.task import make_lwr7_task

            self.task = make_lwr7_task(scenario) if task is None else task
            q0, self.theta0 = self.task.q0, self.task.theta0
            robot = self.task.robot  # the task's Pinocchio model: one for the whole run
            environment = SurfaceContact(robot, self.task.surface, scenario.environment,
                                         scenario.fault_windows("contact_loss"))
            surface = self.task.surface is not None
        self._assemble(arm, robot, q0, scenario.simulation.plant, scenario.robot.tool_length,
                       environment, scenario.controller.period, scenario.force_sensor,
                       scenario.velocity_estimator, scenario.faults,
                       scenario.randomization.get(JOINT_OFFSET_KEY), self.task.plant_friction,
                       meshcat, name,
                       draws=(scenario, check_scenario, environment_keys), surface=surface,
                       drake_point_wall=wall)

    def _assemble(self, arm: Arm, robot, q0, plant_config: MultibodyPlantConfig | float,
                  tool_length: float, env, period_s: float, force_sensor: ForceSensorConfig,
                  velocity_estimator: VelocityEstimatorConfig, faults: list[FaultConfig],
                  initial_q_offset, friction: JointFriction | None, meshcat, name: str,
                  draws=None, surface: bool = True, drake_point_wall=None) -> None:
        """Build the station of ``arm`` into this Diagram: the plant (``plant_config``, or a
        time step [s]) with the arm at rest at ``q0`` [rad], the FRI, the contact block
        ``env`` (``surface``: its force law acts) and the sensors sampled every ``period_s``
        [s]. ``draws``: (scenario, its check, the environment's keys) of the station's
        ScenarioDraws, or None. ``drake_point_wall``: (path, environment section) of Drake's
        own point contact with a path-shaped wall (environment.kind drake_point), or None."""
        self.arm, self.robot = arm, robot
        self.q0 = np.array(q0, dtype=float)
        builder = DiagramBuilder()
        plant, scene_graph = (AddMultibodyPlant(plant_config, builder)
                              if isinstance(plant_config, MultibodyPlantConfig)
                              else AddMultibodyPlantSceneGraph(builder, plant_config))
        plant.set_name("plant")
        drake_point = drake_point_wall is not None
        # Without Drake's contact the planar arm's collision geometry would only cost a
        # geometry query at every derivative evaluation: its links first touch each other
        # at |q2| = 2.53 rad, beyond the joint bounds. Its welded links are then merged, one
        # body per joint: the same dynamics, 2.2 us less a derivative evaluation.
        merge = arm.merge_welded and not drake_point
        instance = add_robot(plant, tool_length, collision=not merge, merge_welded=merge,
                             urdf=arm.urdf)
        if drake_point:
            from mpfc_drake.systems.drake_contact import add_drake_point_contact_wall

            add_drake_point_contact_wall(plant, scene_graph, *drake_point_wall)
        if not arm.fri_block:
            compensate_gravity_exactly(plant, instance)  # the FRI's tau = u + g(q) (5.1)
        plant.Finalize()
        if not merge and not drake_point:  # the URDF's collision geometry, and no Drake contact
            from mpfc_drake.lwr7.robot import exclude_self_collisions

            exclude_self_collisions(plant, scene_graph)  # the surface law is the only contact
        plant.SetDefaultPositions(instance, self.q0)  # at rest at q0: the default context
        if initial_q_offset is not None:  # drawn by SetRandomState (RandomSimulation, ...)
            set_joint_offset_distribution(plant, instance, self.q0, initial_q_offset)
        self.fri = None
        if arm.fri_block:
            self.fri = builder.AddNamedSystem("fri", FriGravityCompensationDiagram(plant))
        builder.AddNamedSystem("environment", env)
        fs, ve = force_sensor, velocity_estimator  # sampled every period_s (Remark 5.1, 5.2.1)
        sensor = builder.AddNamedSystem("force_sensor", ForceSensor(
            period_s, fs.delay_steps, fs.noise_std, fs.seed, size=arm.task_dimension,
            dropout_windows=fault_windows(faults, "sensor_dropout"),
            spike_windows=spike_windows(faults)))
        estimator = builder.AddNamedSystem("velocity_estimator", VelocityEstimator(
            period_s, ve.cutoff_frequency, ve.enabled, n_joints=plant.num_positions()))
        self.scenario_draws = None if draws is None else add_station_draws(
            builder, draws[0], env, sensor, surface, draws[1], environment_keys=draws[2])

        state = plant.get_state_output_port()
        builder.Connect(state, env.GetInputPort("state"))
        actuation = plant.get_actuation_input_port()
        if self.fri is not None:
            builder.Connect(state, self.fri.GetInputPort("state"))
            builder.Connect(self.fri.GetOutputPort("tau"), actuation)
            actuation = self.fri.GetInputPort("u")
        applied = plant.get_applied_generalized_force_input_port()
        # Without a surface (environment.kind none, or Drake's own contact) the environment's
        # J^T f is zero: not wired, so no Python runs at the integrator's stages for it (an
        # unconnected applied force is zero); its other outputs still serve the loggers.
        if friction is None or friction.is_zero:
            if surface:
                builder.Connect(env.GetOutputPort("generalized_force"), applied)
        else:
            n = plant.num_velocities()
            fr = builder.AddNamedSystem("joint_friction", JointFrictionSystem(friction))
            builder.Connect(state, fr.GetInputPort("state"))
            if surface:
                adder = builder.AddNamedSystem("applied_torque", Adder(2, n))
                builder.Connect(env.GetOutputPort("generalized_force"), adder.get_input_port(0))
                builder.Connect(fr.GetOutputPort("tau_friction"), adder.get_input_port(1))
                builder.Connect(adder.get_output_port(), applied)
            else:
                builder.Connect(fr.GetOutputPort("tau_friction"), applied)
        if drake_point:
            from mpfc_drake.systems.drake_contact import add_tool_contact_force_output

            contact_force = add_tool_contact_force_output(builder, plant, robot)
        else:
            contact_force = env.GetOutputPort("contact_force")
        builder.Connect(contact_force, sensor.GetInputPort("force"))
        builder.Connect(state, estimator.GetInputPort("state"))

        builder.ExportInput(actuation, "u")
        blocks = {"plant": plant, "velocity_estimator": estimator, "force_sensor": sensor,
                  "environment": env}
        for exported, (block, port) in STATION_OUTPUTS.items():
            src = (contact_force if exported == "contact_force"
                   else blocks[block].GetOutputPort(port))
            builder.ExportOutput(src, exported)
        self.meshcat_visualizer = None
        if meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

            from mpfc_drake.systems.meshcat_scene import ARM_OPACITY

            # the arm translucent (a slider sets it) over the task's scene
            self.meshcat_visualizer = MeshcatVisualizer.AddToBuilder(
                builder, scene_graph, meshcat, MeshcatVisualizerParams(
                    enable_alpha_slider=True, initial_alpha_slider_value=ARM_OPACITY))
        builder.BuildInto(self)
        self.set_name(name)
        self.plant, self.scene_graph = plant, scene_graph
        self.environment, self.force_sensor, self.velocity_estimator = env, sensor, estimator

    def continuous_view(self, q: np.ndarray, v: np.ndarray | None = None):
        """The station's continuous part at (q, v) for Drake's Linearize: the plant with its
        FRI and the contact law expanded there (mpfc_drake.linearization; the station itself
        mixes discrete samplers with continuous state, which Linearize aborts on)."""
        from mpfc_drake.linearization import ContinuousStationView

        return ContinuousStationView(self, q, v)


def add_station_draws(builder: DiagramBuilder, scenario, environment, sensor,
                      surface: bool, check, environment_keys=(
                          "environment.stiffness", "environment.surface_offset")):
    """The station's ScenarioDraws (systems/scenario_draws.py) of the randomized keys its
    ``environment`` (with a ``surface``: its own contact law) and force ``sensor`` read in
    the context, wired to their ``drawn`` inputs, and exported as ``scenario_draws``; None
    when there are none. The wall's stiffness is drawn here when the controller does not
    assume it (an admittance.assumed_stiffness of its own, or no admittance) or follows the
    drawn value (systems/scenario_draws.py controller_follows), the assumed stiffness when it
    follows it."""
    from mpfc_drake.systems.scenario_draws import (
        ASSUMED_KEY,
        add_scenario_draws,
        connect_drawn,
        context_keys,
        controller_follows,
    )

    follows = controller_follows(scenario)
    available = ["force_sensor.noise_std", "force_sensor.seed"]
    if follows:
        available.append(ASSUMED_KEY)
    if surface:
        available += [k for k in environment_keys if k != "environment.stiffness"
                      or scenario.admittance.kind == "none" or follows
                      or scenario.admittance.assumed_stiffness is not None]
    keys = context_keys(scenario, tuple(available), check)
    if not keys:
        return None
    draws = add_scenario_draws(builder, scenario, keys)
    connect_drawn(builder, draws, environment, environment_keys)
    connect_drawn(builder, draws, sensor, ("force_sensor.noise_std", "force_sensor.seed"))
    builder.ExportOutput(draws.GetOutputPort("values"), "scenario_draws")
    return draws


def add_station(builder: DiagramBuilder, scenario, meshcat=None, name: str = "station",
                task=None) -> Station:
    """Add the scenario's :class:`Station` (either arm: its ``arm``) to ``builder`` and
    return it. ``name``: another name than ``station`` for a second arm in the same diagram;
    ``task``: another task of the scenario's arm than its own."""
    return builder.AddSystem(Station(scenario, meshcat, name, task))
