"""The task a scenario describes, built in one place: path, force direction, robot, friction.

Every consumer (the station and controllers of diagram.py, the OCP, the force-feasibility
check, the plots, identify, report) builds these from a scenario through :func:`make_task`,
so that the path, the direction of the admittance (4.23) and the models cannot drift apart.
This module depends only on the scenario schema and the models (no Drake systems), so
``ocp/`` may use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import RobotConfig, Scenario
from mpfc_drake.paths import Path, make_path
from mpfc_drake.robot import JointFriction, RobotModel


def plant_friction(robot: RobotConfig | Scenario) -> JointFriction:
    """The simulated arm's joint friction tau_F(v) of (5.1) (``robot.friction_*`` keys)."""
    r = robot.robot if isinstance(robot, Scenario) else robot
    return JointFriction(np.asarray(r.friction_viscous, dtype=float),
                         np.asarray(r.friction_coulomb, dtype=float),
                         r.friction_smoothing_velocity)


@dataclass(frozen=True)
class Task:
    """What a scenario's controllers and station share (path-plane coordinates, SI)."""

    path: Path
    """The path p(theta) to follow (2.1)."""
    direction: ForceDirection
    """The unit direction d(theta) of the force and of the path update (4.23)."""
    robot: RobotModel
    """The simulated arm, with gravity (the plant side: FRI, inverse kinematics, contact)."""
    robot_model: RobotModel
    """The controller's model: no gravity, the FRI adds g(q) (5.2a)."""
    plant_friction: JointFriction
    """The simulated arm's joint friction (5.1)."""
    model_friction: JointFriction | None
    """The friction the controller's model assumes (``robot.model_friction_scale`` times the
    plant's), None when zero."""


def make_task(scenario: Scenario) -> Task:
    """The one factory of (path, direction, robot, friction) from a scenario."""
    path = make_path(scenario.path)
    a = scenario.admittance
    friction = plant_friction(scenario.robot)
    model_friction = friction.scaled(scenario.robot.model_friction_scale)
    return Task(path=path,
                direction=ForceDirection(path, a.direction, a.axis),
                robot=RobotModel(scenario.robot.tool_length, with_gravity=True),
                robot_model=RobotModel(scenario.robot.tool_length, with_gravity=False),
                plant_friction=friction,
                model_friction=None if model_friction.is_zero else model_friction)
