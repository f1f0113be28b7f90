"""Path helpers of the tests (imported by test modules; pytest puts tests/ on sys.path):
lwr7_helix's path and lwr7_sphere_force's ball and path, read from their diagrams/ files,
a path frame's derivative and the inverse kinematics along a sampled path."""

import numpy as np

from mpfc_drake.config import load_scenario
from mpfc_drake.lwr7.paths import Ball, Helix, LatitudeCircle, make_path, make_surface
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model


def task_helix() -> Helix:
    """lwr7_helix's path."""
    return make_path(load_scenario("lwr7_helix").path)


def task_ball() -> Ball:
    """lwr7_sphere_force's ball."""
    return make_surface(load_scenario("lwr7_sphere_force").surface)


def task_ball_circle() -> LatitudeCircle:
    """lwr7_sphere_force's path: a circle of latitude on its ball."""
    return make_path(load_scenario("lwr7_sphere_force").path, task_ball())


def frame_derivative(path, theta):
    """dR/dtheta (..., 3, 3) of the path's frame R = [t n b] (Path.frame)."""
    return np.stack([path.embed(path.tangent_derivative(theta)),
                     path.embed(path.normal_derivative(theta)),
                     path.binormal_derivative(theta)], axis=-1)


def track(robot: Lwr7Model, points: np.ndarray, q_seed: np.ndarray = POSTURE_RAD,
          posture: np.ndarray | None = POSTURE_RAD) -> np.ndarray:
    """Joint positions (K, n) reaching each of ``points`` (K, 3) in turn, each inverse
    kinematics warm-started at the previous one (a continuous joint path, no branch switch)."""
    Q = np.empty((len(points), robot.nq))
    q = np.asarray(q_seed, dtype=float)
    for k, p in enumerate(np.asarray(points, dtype=float)):
        q = Q[k] = robot.inverse_kinematics(p, q, posture)
    return Q
