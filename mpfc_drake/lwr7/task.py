"""A seven-joint scenario's task: its path, its surface and the start of the arm.

The start: the arm at rest with the tool on the path at theta_min, found by the
inverse kinematics of lwr7.robot.Lwr7Model (damped least squares on the position, the
redundancy resolved towards the posture q_p by the null-space step), strictly inside every
joint position limit; or the scenario's ``robot.initial_q`` when given, which must then put
the tool on the path as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpfc_drake.config import ConfigError
from mpfc_drake.config.lwr7 import Lwr7Scenario
from mpfc_drake.lwr7.paths import Helix, LatitudeCircle, Path3D, TableLine
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.lwr7.surfaces import Ball, Table

#: The start's tool point must lie this close to p(theta_min) [m].
START_TOLERANCE_M = 1e-9
#: The start's least distance to a joint position limit [rad] (about 3 deg).
START_LIMIT_MARGIN_RAD = 0.05


@dataclass(frozen=True)
class Lwr7Task:
    """What a seven-joint run follows and presses on, and where the arm starts.

    robot: the Pinocchio model; path: p(theta) with its frame; surface: a Ball, a Table or
    None; posture: q_p [rad] (7,); q0: the start at rest [rad] (7,); theta0 = theta_min."""

    robot: Lwr7Model
    path: Path3D
    surface: Ball | Table | None
    posture: np.ndarray
    q0: np.ndarray
    theta0: float


def make_surface(scenario: Lwr7Scenario) -> Ball | Table | None:
    """The scenario's surface (``surface`` section) as lwr7/surfaces.py geometry."""
    s = scenario.surface
    if s.kind == "ball":
        return Ball(center=tuple(s.center), radius=s.radius)
    if s.kind == "table":
        return Table(point=tuple(s.point), normal=tuple(s.normal))
    return None


def make_path(scenario: Lwr7Scenario, surface: Ball | Table | None) -> Path3D:
    """The scenario's path (``path`` section); a latitude circle lies on the ball, a line on
    the table."""
    p = scenario.path
    if p.kind == "helix":
        return Helix(p.center, p.radius, p.rise, p.theta_min, p.theta_max)
    if p.kind == "latitude_circle":
        return LatitudeCircle(surface, math.radians(p.polar_angle_deg), p.theta_min,
                              p.theta_max)
    return TableLine(surface, p.start, p.end, p.theta_min, p.theta_max)


def start_configuration(robot: Lwr7Model, path: Path3D, posture: np.ndarray,
                        initial_q: list[float] | None = None) -> np.ndarray:
    """q0 [rad] (7,): the tool at p(theta_min), at least START_LIMIT_MARGIN_RAD inside
    every joint position limit; by inverse kinematics from the posture (its tie-break)
    unless ``initial_q`` is given. ConfigError naming robot.initial_q / path otherwise."""
    target = path.position(path.theta_min)
    key = "robot.initial_q" if initial_q else "path"
    if initial_q:
        q0 = np.asarray(initial_q, dtype=float)
    else:
        q0 = robot.inverse_kinematics(target, posture, posture)
    error = float(np.linalg.norm(robot.tool_position(q0) - target))
    if error > START_TOLERANCE_M:
        raise ConfigError(f"{key}: the start puts the tool {error:.2e} m from p(theta_min) = "
                          f"{np.round(target, 4).tolist()} (allowed: {START_TOLERANCE_M:g} m)")
    margin = robot.limits.position_margin(q0)
    if margin.min() < START_LIMIT_MARGIN_RAD:
        j = int(np.argmin(margin))
        raise ConfigError(f"{key}: the start has joint {j + 1} at {q0[j]:.3f} rad, "
                          f"{margin[j]:.3f} rad from its limit (needs >= "
                          f"{START_LIMIT_MARGIN_RAD} rad inside)")
    return q0


def make_task(scenario: Lwr7Scenario) -> Lwr7Task:
    """The task of a checked scenario; ConfigError if its start cannot be reached."""
    robot = Lwr7Model(scenario.robot.tool_length)
    surface = make_surface(scenario)
    path = make_path(scenario, surface)
    posture = np.asarray(scenario.robot.posture or POSTURE_RAD, dtype=float)
    margin = robot.limits.position_margin(posture)
    if margin.min() < 0.0:
        raise ConfigError(f"robot.posture: must lie inside the joint limits, got "
                          f"{np.round(posture, 4).tolist()} rad")
    q0 = start_configuration(robot, path, posture, scenario.robot.initial_q)
    return Lwr7Task(robot, path, surface, posture, q0, float(path.theta_min))
