"""Static force feasibility (mpfc_drake.feasibility): J^T F_d d against controller.u_bound."""

import warnings

import numpy as np
import pytest

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import load_scenario
from mpfc_drake.feasibility import (
    ForceFeasibilityWarning,
    force_feasibility,
    scenario_feasibility,
)
from mpfc_drake.paths import make_path
from mpfc_drake.robot import RobotModel


def _check(name, overrides=(), warn=True):
    s = load_scenario(name, list(overrides))
    path = make_path(s.path)
    robot = RobotModel(s.robot.tool_length, with_gravity=False)
    direction = ForceDirection(path, s.admittance.direction, s.admittance.axis)
    return force_feasibility(s, robot, path, direction, warn=warn)


def test_circle_10N_feasible_with_table_c4_bounds():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ForceFeasibilityWarning)
        r = _check("circle_force")
    assert r.ok and r.worst_torque_ratio <= 1.0
    # SPEC's feasibility notes: up to 6.8 N m at joint 2 and 4.7 N m at joint 4.
    assert r.max_torque_Nm[0] == pytest.approx(6.8, abs=0.05)
    assert r.max_torque_Nm[1] == pytest.approx(4.7, abs=0.05)
    assert r.max_force_N > 10.0


def test_circle_10N_infeasible_with_table_c2_bounds_warns():
    with pytest.warns(ForceFeasibilityWarning, match="NOT feasible"):
        r = _check("circle_force_tight")
    assert not r.ok
    assert r.worst_torque_ratio > 1.0
    assert r.max_force_N < 10.0
    assert r.max_force_N == pytest.approx(10.0 / r.worst_torque_ratio)
    assert r.worst_theta is not None and -2 * np.pi <= r.worst_theta <= 0.0


def test_sine_5N_along_y1_feasible_with_table_c2_bounds():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ForceFeasibilityWarning)
        r = _check("sine_force")
    assert r.ok
    assert load_scenario("sine_force").controller.u_bound == [6.0, 3.0]
    # joint 2 carries F * (height of the tool above joint 2) at most: 5 N * 0.55 m
    assert r.max_torque_Nm[0] == pytest.approx(2.75, abs=0.01)
    assert r.max_torque_Nm[1] < 3.0


def test_no_contact_or_no_force_law_is_ok():
    assert _check("circle_pf").ok
    r = _check("circle_force", ["environment.kind=none", "controller.u_bound=[0.1, 0.1]"])
    assert r.ok and r.worst_theta is None
    r = _check("circle_force", ["admittance.kind=none", "controller.u_bound=[0.1, 0.1]"])
    assert r.ok


def test_impedance_controller_is_checked():
    r = _check("impedance_circle", ["controller.u_bound=[6, 3]"], warn=False)
    assert not r.ok


def test_ball_scenarios_feasible():
    for name in ("ball_nominal", "ball_zero_stiffness", "ball_zero_force"):
        assert scenario_feasibility(load_scenario(name), warn=False).ok, name


@pytest.mark.parametrize("name", ["circle_force", "sine_force", "varying_stiffness",
                                  "noise_nominal", "ball_zero_stiffness"])
def test_environment_material_lies_where_d_points(name):
    """Pressing along d penetrates the surface and yields a positive exerted force."""
    from mpfc_drake.systems.environment import PathSurfaceEnvironment

    s = load_scenario(name)
    path = make_path(s.path)
    robot = RobotModel(s.robot.tool_length)
    direction = ForceDirection(path, s.admittance.direction, s.admittance.axis)
    env = PathSurfaceEnvironment(robot, path, s.environment)
    for theta in np.linspace(path.theta_min, path.theta_max, 7)[1:-1]:
        gamma = s.environment.surface_offset + s.environment.radius_variation + 0.003
        q = robot.inverse_kinematics(direction.updated_path(theta, gamma), s.robot.elbow)
        _, _, f_on_tool, delta = env.evaluate(q, np.zeros(2), 0.0)
        assert delta > 0.0, (name, theta)
        assert direction.exerted_force(theta, f_on_tool) > 0.0, (name, theta)
        q = robot.inverse_kinematics(direction.updated_path(theta, -0.003), s.robot.elbow)
        assert env.evaluate(q, np.zeros(2), 0.0)[3] < 0.0  # backing off: no contact
