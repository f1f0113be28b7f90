"""The seven-joint station: plant, FRI gravity compensation, the compliant surface, the
force sensor and the velocity estimator (the planar station's, mpfc_drake/station.py).

    u --> fri --tau--> plant --state--+--> environment --contact_force--> force_sensor
                         ^            |         |                              |
                         +-- J^T f ---|---------+                       measured_force
                                      +--> velocity_estimator --> estimated_state

A Diagram with exported ports (the Drake way of mpfc_drake/station.py, after manipulation's
MakeHardwareStation), to be added to the user's own builder and wired to a controller. Its
default context is the arm at rest at ``q0``.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    AddMultibodyPlantSceneGraph,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import Diagram, DiagramBuilder

from mpfc_drake.config import ConfigError, EnvironmentConfig
from mpfc_drake.config.lwr7 import Lwr7ControllerConfig
from mpfc_drake.config.schema import FaultConfig, ForceSensorConfig, VelocityEstimatorConfig
from mpfc_drake.lwr7.environment import SurfaceContact
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model, add_lwr7, exclude_self_collisions
from mpfc_drake.lwr7.surfaces import Ball, Table
from mpfc_drake.randomization import set_joint_offset_distribution
from mpfc_drake.station import add_sensors
from mpfc_drake.systems.fri import FriGravityCompensationDiagram

#: The station's exported output ports: name -> (inner block, its port).
LWR7_OUTPUTS = {
    "state": ("plant", "state"),
    "tool_position": ("environment", "tool_position"),
    "contact_force": ("environment", "contact_force"),
    "estimated_state": ("velocity_estimator", "estimated_state"),
    "measured_force": ("force_sensor", "measured_force"),
}


class Lwr7Station(Diagram):
    """The seven-joint LWR IV with its FRI against a ball, a table or free space.

    .. pydrake_system::

        name: Lwr7Station
        input_ports:
        - u
        output_ports:
        - state
        - tool_position
        - contact_force
        - estimated_state
        - measured_force

    u: the commanded joint torque [N m] (7,) before the FRI adds g(q) (5.1). state: the
    plant's (q, q') [rad, rad/s] (14,). tool_position: y = h(q) [m] (3,), base frame.
    contact_force: the environment's force on the tool [N] (3,), base frame.
    estimated_state: (q_k, v_est_k) [rad, rad/s] (14,) sampled every ``period_s``
    (Sec. 5.2.1; the true v_k with the estimator disabled). measured_force: the sensor's
    sample-and-hold of contact_force [N] (3,), delayed and noisy (Remark 5.1).

    ``q0`` [rad]: the start at rest (default: lwr7.robot.POSTURE_RAD), inside the joint
    limits. ``plant_time_step`` [s]: 0 for a continuous plant. ``meshcat``: a Meshcat
    instance to draw the arm in (Drake's MeshcatVisualizer; the task's own scene is
    lwr7/meshcat_scene.py), or None. ``period_s`` [s]: the sensors' sampling period, the
    controller's. ``force_sensor``, ``velocity_estimator``: the scenario's sections
    (default: delay 0, no noise, estimator disabled). ``faults``: the scenario's faults
    the station suffers (contact_loss, sensor_dropout, force_spike). Attributes:
    ``robot``, ``plant``, ``scene_graph``, ``environment``, ``fri``, ``force_sensor``,
    ``velocity_estimator``, ``q0``, ``meshcat_visualizer``. ``initial_q_offset``: a Drake
    schema distribution (mpfc_drake.randomization) of the offset [rad] added to q0 by
    SetRandomState; None: none. ``plant_config``: the scenario's simulation.plant (Drake's
    MultibodyPlantConfig: its time step and contact settings) instead of
    ``plant_time_step``. ``scenario``: the whole scenario, whose randomized
    environment.stiffness and force-sensor keys the blocks then read in the context
    (``scenario_draws``, systems/scenario_draws.py; SetRandomContext draws them).
    """

    def __init__(self, surface: Ball | Table | None = None,
                 environment: EnvironmentConfig | None = None,
                 q0: np.ndarray | None = None, tool_length: float = 0.0,
                 plant_time_step: float = 0.0, meshcat=None, name: str = "lwr7_station",
                 period_s: float = Lwr7ControllerConfig.period,
                 force_sensor: ForceSensorConfig | None = None,
                 velocity_estimator: VelocityEstimatorConfig | None = None,
                 faults: list[FaultConfig] | None = None, initial_q_offset=None,
                 plant_config: MultibodyPlantConfig | None = None, scenario=None):
        super().__init__()
        robot = Lwr7Model(tool_length)
        self.q0 = np.array(POSTURE_RAD if q0 is None else q0, dtype=float)
        if self.q0.shape != (robot.nq,):
            raise ConfigError(f"q0: must have {robot.nq} joint positions, got {self.q0.size}")
        if np.any(robot.limits.position_margin(self.q0) < 0.0):
            raise ConfigError(f"q0: must lie inside the joint limits, got "
                              f"{np.round(self.q0, 4).tolist()} rad")
        config = environment if environment is not None else EnvironmentConfig(kind="spring")
        builder = DiagramBuilder()
        plant, scene_graph = (AddMultibodyPlantSceneGraph(builder, plant_time_step)
                              if plant_config is None else AddMultibodyPlant(plant_config, builder))
        plant.set_name("plant")
        instance = add_lwr7(plant, tool_length)
        plant.Finalize()
        exclude_self_collisions(plant, scene_graph)  # the surface law is the only contact
        plant.SetDefaultPositions(instance, self.q0)
        if initial_q_offset is not None:  # drawn by SetRandomState; the default stays q0
            set_joint_offset_distribution(plant, instance, self.q0, initial_q_offset)

        fri = builder.AddNamedSystem("fri", FriGravityCompensationDiagram(plant))
        env = builder.AddNamedSystem("environment", SurfaceContact(robot, surface, config))
        faults = faults or []
        sensor, estimator = add_sensors(
            builder, period_s, force_sensor or ForceSensorConfig(),
            velocity_estimator or VelocityEstimatorConfig(), faults, robot.nq, force_size=3)
        env.contact_loss_windows = [f.window for f in faults if f.kind == "contact_loss"]
        self.scenario_draws = None
        if scenario is not None:  # its randomized keys the blocks read in the context
            from mpfc_drake.config.lwr7 import check_lwr7_scenario
            from mpfc_drake.station import add_station_draws

            self.scenario_draws = add_station_draws(
                builder, scenario, env, sensor, surface is not None, check_lwr7_scenario,
                environment_keys=("environment.stiffness",))
        state = plant.get_state_output_port()
        builder.Connect(state, fri.GetInputPort("state"))
        builder.Connect(fri.GetOutputPort("tau"), plant.get_actuation_input_port())
        builder.Connect(state, env.GetInputPort("state"))
        builder.Connect(env.GetOutputPort("generalized_force"),
                        plant.get_applied_generalized_force_input_port())
        builder.Connect(env.GetOutputPort("contact_force"), sensor.GetInputPort("force"))
        builder.Connect(state, estimator.GetInputPort("state"))
        builder.ExportInput(fri.GetInputPort("u"), "u")
        blocks = {"plant": plant, "environment": env, "force_sensor": sensor,
                  "velocity_estimator": estimator}
        for exported, (block, port) in LWR7_OUTPUTS.items():
            builder.ExportOutput(blocks[block].GetOutputPort(port), exported)
        self.meshcat_visualizer = None
        if meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer

            self.meshcat_visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph,
                                                                     meshcat)
        builder.BuildInto(self)
        self.set_name(name)
        self.robot, self.plant, self.scene_graph = robot, plant, scene_graph
        self.environment, self.fri = env, fri
        self.force_sensor, self.velocity_estimator = sensor, estimator

    def continuous_view(self, q: np.ndarray, v: np.ndarray | None = None):
        """The station's continuous part at (q, v) for Drake's Linearize: the plant with its
        FRI and the contact law expanded there (mpfc_drake.linearization)."""
        from mpfc_drake.linearization import ContinuousStationView

        return ContinuousStationView(self, q, v)
