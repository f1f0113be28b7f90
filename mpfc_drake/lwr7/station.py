"""The seven-joint station: mpfc_drake.station.Station of the LWR IV with all seven joints
active, built from its parts (a surface, an environment section, a start) instead of a
scenario, for scripts that wire their own controller to it.

    u --> fri --tau--> plant --state--+--> environment --contact_force--> force_sensor
                         ^            |         |                              |
                         +-- J^T f ---|---------+                       measured_force
                                      +--> velocity_estimator --> estimated_state
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlantConfig

from mpfc_drake.config import ConfigError, ControllerConfig, EnvironmentConfig
from mpfc_drake.config.schema import (
    FaultConfig,
    ForceSensorConfig,
    VelocityEstimatorConfig,
    fault_windows,
)
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.paths import Ball, Table
from mpfc_drake.robot import SEVEN_JOINT_ARM
from mpfc_drake.station import Station
from mpfc_drake.systems.environment import SurfaceContact


class Lwr7Station(Station):
    """The seven-joint LWR IV with its FRI against a ball, a table or free space: the
    :class:`~mpfc_drake.station.Station` (the same ports; u (7,), state (14,), the forces and
    the tool position (3,) in the base frame) of the given parts.

    ``q0`` [rad]: the start at rest (default: lwr7.robot.POSTURE_RAD), inside the joint
    limits. ``plant_time_step`` [s]: 0 for a continuous plant. ``meshcat``: a Meshcat
    instance to draw the arm in (Drake's MeshcatVisualizer; the task's own scene is
    lwr7/meshcat_scene.py), or None. ``period_s`` [s]: the sensors' sampling period, the
    controller's. ``force_sensor``, ``velocity_estimator``: the scenario's sections
    (default: delay 0, no noise, estimator disabled). ``faults``: the scenario's faults
    the station suffers (contact_loss, sensor_dropout, force_spike). ``initial_q_offset``:
    a Drake schema distribution (mpfc_drake.randomization) of the offset [rad] added to q0
    by SetRandomState; None: none. ``plant_config``: the scenario's simulation.plant
    (Drake's MultibodyPlantConfig: its time step and contact settings) instead of
    ``plant_time_step``. ``scenario``: the whole scenario, whose randomized
    environment.stiffness and force-sensor keys the blocks then read in the context
    (``scenario_draws``, systems/scenario_draws.py; SetRandomContext draws them).
    """

    def __init__(self, surface: Ball | Table | None = None,
                 environment: EnvironmentConfig | None = None,
                 q0: np.ndarray | None = None, tool_length: float = 0.0,
                 plant_time_step: float = 0.0, meshcat=None, name: str = "lwr7_station",
                 period_s: float = ControllerConfig.period,
                 force_sensor: ForceSensorConfig | None = None,
                 velocity_estimator: VelocityEstimatorConfig | None = None,
                 faults: list[FaultConfig] | None = None, initial_q_offset=None,
                 plant_config: MultibodyPlantConfig | None = None, scenario=None):
        super(Station, self).__init__()  # Diagram's: the parts below, not a scenario's
        robot = Lwr7Model(tool_length)
        q0 = np.array(POSTURE_RAD if q0 is None else q0, dtype=float)
        if q0.shape != (robot.nq,):
            raise ConfigError(f"q0: must have {robot.nq} joint positions, got {q0.size}")
        if np.any(robot.limits.position_margin(q0) < 0.0):
            raise ConfigError(f"q0: must lie inside the joint limits, got "
                              f"{np.round(q0, 4).tolist()} rad")
        config = environment if environment is not None else EnvironmentConfig(kind="spring")
        env = SurfaceContact(robot, surface, config,
                             fault_windows(faults or [], "contact_loss"))
        draws = None
        if scenario is not None:  # its randomized keys the blocks read in the context
            from mpfc_drake.config import check_scenario

            draws = (scenario, check_scenario, ("environment.stiffness",))
        self._assemble(SEVEN_JOINT_ARM, robot, q0,
                       plant_time_step if plant_config is None else plant_config, tool_length,
                       env, period_s, force_sensor or ForceSensorConfig(),
                       velocity_estimator or VelocityEstimatorConfig(), faults or [],
                       initial_q_offset, None, meshcat, name, draws, surface is not None)
