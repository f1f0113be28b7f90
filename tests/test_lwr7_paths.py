"""The 3-D paths: their geometry, orthonormal frames, derivatives, nearest point, and
their reachability by the seven-joint arm inside its joint limits."""

import math

import numpy as np
import pytest
from _paths import frame_derivative, task_ball, task_ball_circle, task_helix, track

from mpfc_drake.config import ConfigError
from mpfc_drake.lwr7.paths import TableLine, task_table, task_table_line
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model

PATHS = {"helix": task_helix, "ball": task_ball_circle, "table": task_table_line}


@pytest.fixture(params=sorted(PATHS))
def path(request):
    return PATHS[request.param]()


def _helix_general_frame(helix, theta):
    """(t, n, b, n', b') of a helix by the general Frenet-Serret formulas from p', p'' and
    the third derivative (r sin, -r cos, 0): t = p'/|p'|, n = t'/|t'|, b = t x n,
    n' = |p'| (-kappa t + tau b), b' = -|p'| tau n, kappa = |p' x p''| / |p'|^3,
    tau = (p' x p'') . p^(3) / |p' x p''|^2."""
    d1, d2 = helix.first(theta), helix.second(theta)
    d3 = np.stack([helix.radius * np.sin(theta), -helix.radius * np.cos(theta),
                   np.zeros_like(theta)], axis=-1)
    speed = np.linalg.norm(d1, axis=-1, keepdims=True)
    t = d1 / speed
    n = (d2 - t * np.sum(t * d2, axis=-1, keepdims=True)) / speed
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    b = np.cross(t, n)
    cross = np.cross(d1, d2)
    c2 = np.sum(cross * cross, axis=-1, keepdims=True)
    kappa = np.sqrt(c2) / speed**3
    torsion = np.sum(cross * d3, axis=-1, keepdims=True) / c2
    return t, n, b, speed * (-kappa * t + torsion * b), -speed * torsion * n


def _theta(path, count=97):
    return np.linspace(path.theta_min, path.theta_max, count)


def test_frame_is_orthonormal_and_right_handed(path):
    R = path.frame(_theta(path))
    np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    np.testing.assert_allclose(R[:, :, 0], path.tangent(_theta(path)), atol=1e-15)


def test_derivatives_match_finite_differences(path):
    th, h = _theta(path), 1e-5
    for f, df in ((path.position, path.first), (path.first, path.second),
                  (path.frame, lambda th: frame_derivative(path, th))):
        fd = (f(th + h) - f(th - h)) / (2 * h)
        np.testing.assert_allclose(df(th), fd, atol=1e-8)


def test_nearest_point_recovers_the_parameter(path):
    for theta0 in (-5.0, -2.5, -0.7):
        y = path.position(theta0) + 0.004 * path.normal(theta0) - 0.002 * path.binormal(theta0)
        assert abs(path.nearest(y) - theta0) < 1e-9
        p = path.offset(theta0, 0.01, "binormal")
        np.testing.assert_allclose(p - path.position(theta0), 0.01 * path.binormal(theta0))


def test_the_issues_geometry():
    helix, th = task_helix(), np.linspace(-2 * math.pi, 0.0, 13)
    expected = np.column_stack([0.5 + 0.1 * np.cos(th), 0.1 * np.sin(th),
                                0.5 + 0.1 * th / (2 * math.pi)])
    np.testing.assert_allclose(helix.position(th), expected, atol=1e-15)
    # Frenet: the principal normal points at the helix's axis (horizontal)
    axis_point = np.column_stack([np.full_like(th, 0.5), np.zeros_like(th), expected[:, 2]])
    np.testing.assert_allclose(helix.normal(th)[:, :2],
                               (axis_point - expected)[:, :2] / 0.1, atol=1e-12)

    ball, circle = task_ball(), task_ball_circle()
    p = circle.position(th)
    rel = p - np.array(ball.center)
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 0.12, atol=1e-15)
    np.testing.assert_allclose(rel[:, 2] / 0.12, math.cos(math.radians(60.0)), atol=1e-15)
    np.testing.assert_allclose(circle.normal(th), rel / 0.12, atol=1e-15)  # ball's normal

    line, table = task_table_line(), task_table()
    np.testing.assert_allclose(line.position(-2 * math.pi), [0.45, -0.15, 0.25])
    np.testing.assert_allclose(line.position(0.0), [0.45, 0.15, 0.25])
    np.testing.assert_allclose(line.binormal(th), np.broadcast_to(table.normal, (13, 3)))
    with pytest.raises(ConfigError, match="path.start: must lie on the table"):
        TableLine(table, (0.45, -0.15, 0.3), (0.45, 0.15, 0.25))
    with pytest.raises(ConfigError, match="direction: must be one of"):
        line.axis("sideways", 0.0)


def test_every_path_point_is_reachable_inside_the_joint_limits(path):
    """Inverse kinematics (Pinocchio), warm-started along the path, pulled towards the
    documented posture lwr7.robot.POSTURE_RAD: the whole path within 1e-10 m, every joint
    inside its limits with a margin, no singular configuration, a continuous joint path."""
    robot = Lwr7Model()
    points = path.sample(25)
    Q = track(robot, points, POSTURE_RAD)
    for q, p in zip(Q, points, strict=True):
        assert np.linalg.norm(robot.tool_position(q) - p) < 1e-10
        assert np.min(np.linalg.svd(robot.tool_jacobian(q), compute_uv=False)) > 0.1  # [m]
    assert np.min(robot.limits.position_margin(Q)) > 0.1  # [rad]
    assert np.max(np.abs(np.diff(Q, axis=0))) < 0.2  # [rad] between neighbouring samples


def test_closed_form_frames_equal_the_general_formulas(path):
    """The paths' frames in closed form (the NMPC evaluates them at every sample) are the
    general ones: Frenet-Serret from p', p'', p''' (helix), the ball's outward normal at
    p (circle of latitude), m x t and m (table line); frenet() is (p, p', n, n')."""
    from mpfc_drake.lwr7.paths import Helix, LatitudeCircle, Path3D
    from mpfc_drake.paths import Path

    th = np.random.default_rng(5).uniform(path.theta_min, path.theta_max, 23)
    t = Path.tangent(path, th)  # p' / |p'|
    np.testing.assert_allclose(path.tangent(th), t, atol=1e-15)
    np.testing.assert_allclose(path.tangent_derivative(th), Path.tangent_derivative(path, th),
                               atol=1e-14)
    if isinstance(path, Helix):
        t_g, n, b, dn, db = _helix_general_frame(path, th)
        np.testing.assert_allclose(path.binormal_derivative(th), db, atol=1e-14)
    elif isinstance(path, LatitudeCircle):
        n = path.ball.outward_normal(path.position(th))
        dn = path.first(th) / path.ball.radius
    else:
        m = path.table.outward_normal()
        n = np.cross(m, t)
        dn = np.zeros_like(n)
        np.testing.assert_allclose(path.binormal(th), np.tile(m, (len(th), 1)), atol=1e-15)
    np.testing.assert_allclose(path.normal(th), n, atol=1e-14)
    np.testing.assert_allclose(path.normal_derivative(th), dn, atol=1e-14)
    np.testing.assert_allclose(path.binormal(th), np.cross(t, n), atol=1e-14)
    np.testing.assert_allclose(path.binormal_derivative(th),
                               Path3D.binormal_derivative(path, th), atol=1e-14)
    for got, want in zip(path.frenet(th), (path.position(th), path.first(th), n, dn),
                         strict=True):
        np.testing.assert_allclose(got, want, atol=1e-14)
    for f in (path.position, path.tangent, path.normal, path.binormal, path.normal_derivative,
              path.binormal_derivative):
        assert f(-1.0).shape == (3,)
        np.testing.assert_array_equal(f(-1.0), f(np.array([-1.0]))[0])
