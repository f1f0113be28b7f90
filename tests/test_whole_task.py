"""The whole task: what held the 10 N circle back, the path end, off-path starts,
laps and the default duration. The full traversals are slow tests (test_whole_task_slow.py)."""

import math

import numpy as np
import pytest

from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.paths import make_path
from mpfc_drake.solvers.rti import RtiSolver


def _pressing_at_rest(reference: str, theta: float = -5.46, force: float = 10.0):
    """The converged plan from rest on the updated path at theta, pressing with ``force``
    along the normal (gamma = F / k_e), as circle_force holds it where it stalled."""
    s = load_scenario("circle_force", [f"controller.input_cost_reference={reference}"])
    ocp = PathFollowingOcp.from_scenario(s)
    gamma = force / s.environment.stiffness
    y = ocp.direction.updated_path(theta, gamma)
    q = ocp.robot.inverse_kinematics(y)
    x0 = np.concatenate([q, [0.0, 0.0, theta, 0.0, gamma, 0.0]])
    f_tool = -force * ocp.direction(theta)  # the wall pushes back: (4.23)
    p = ocp.parameters(q, theta, f_tool)
    W0 = np.zeros((ocp.N, ocp.nu))
    W0[:, :2] = ocp.cost.input_reference(p)[:2] if reference == "held_force" else 0.0
    sol = RtiSolver(ocp).solve(x0, p, ocp.rollout(x0, W0, p), W0, cold=True)
    assert sol.ok
    return ocp, sol, p


def test_literal_input_cost_brakes_at_rest_while_pressing():
    """The cause of the stall: with R on the literal u (5.4), the torque that holds the
    measured force makes accelerating along the path cost at first order, so from rest at
    theta = -5.46 the plan stays at rest."""
    _, sol, _ = _pressing_at_rest("zero")
    assert sol.X[-1, 5] < 1e-4


def test_input_cost_on_the_torque_beyond_the_held_force_moves_on():
    """Measured from the held torque, the same start accelerates (theta'_N 0.009 over the
    30 ms horizon; repeated each sample, the closed loop reaches the bound 0.4)."""
    ocp, sol, _ = _pressing_at_rest("held_force")
    assert sol.X[-1, 5] > 4e-3
    assert np.all(sol.W[:, 2] >= 0.0)
    # Without contact both references are the same cost (Table 5.1 is unchanged).
    p0 = ocp.parameters(sol.X[0, :2], sol.X[0, 4], np.zeros(2))
    assert np.all(ocp.cost.input_reference(p0) == 0.0)


def test_input_reference_enters_rti_and_nlp_alike():
    """One OCP, one optimum: the RTI's converged plan and SNOPT's agree with the reference."""
    from mpfc_drake.solvers.nlp import NlpSolver

    ocp, sol, p = _pressing_at_rest("held_force", theta=-3.0)
    nlp = NlpSolver(ocp, "snopt", 300).solve(sol.X[0], p, sol.X, sol.W)
    assert nlp.ok
    assert np.max(np.abs(nlp.W[0, :2] - sol.W[0, :2])) < 1e-2
    c_nlp, c_rti = ocp.cost(nlp.X, nlp.W, p), ocp.cost(sol.X, sol.W, p)
    assert abs(c_nlp - c_rti) < 1e-6 * c_rti


def test_virtual_state_at_the_path_end_can_stop():
    """(theta_max, theta' > 0) leaves the next QP infeasible; the projection makes it a
    state the timing law can stop from, and is inactive away from the end."""
    ocp = PathFollowingOcp.from_scenario(load_scenario("circle_pf"))
    z = ocp.viable_virtual_state(np.array([1e-9, 8e-8]))
    assert z[0] == 0.0 and z[1] == 0.0
    z = ocp.viable_virtual_state(np.array([-0.5, 0.4]))
    assert np.array_equal(z, [-0.5, 0.4])
    z = ocp.viable_virtual_state(np.array([-3e-5, 0.4]))
    assert z[1] == pytest.approx(2 * 3e-5 / ocp.s.period_s)


@pytest.mark.parametrize(("dq2", "theta0_from_start"), [(+0.02, 0.0), (-0.02, 0.14)])
def test_off_path_start_is_the_nearest_point_ahead(dq2, theta0_from_start):
    """Fig. 5.27: behind the start of the closed circle the run starts at theta_min, not at
    the circle's far end (the global nearest point, theta = -0.12)."""
    from mpfc_drake.robot import RobotModel
    from mpfc_drake.station import initial_configuration

    s = load_scenario("circle_pf")
    robot, path = RobotModel(0.0), make_path(s.path)
    q_start, _ = initial_configuration(s, robot, path)
    s.robot.initial_q = [q_start[0] + dq2, q_start[1]]
    _, theta0 = initial_configuration(s, robot, path)
    assert theta0 - path.theta_min == pytest.approx(theta0_from_start, abs=0.01)
    y = robot.tool_position(np.asarray(s.robot.initial_q))
    if dq2 > 0:
        assert path.nearest(y) > -0.2  # what the global rule picked


def test_laps_extend_a_closed_path():
    s = load_scenario("circle_pf", ["path.laps=2"])
    assert s.path.parameter_range() == pytest.approx((-4 * math.pi, 0.0))
    path = make_path(s.path)
    assert np.allclose(path.position(-4 * math.pi), path.position(0.0))
    ocp = PathFollowingOcp.from_scenario(s)
    assert ocp.x_lower[4] == pytest.approx(-4 * math.pi)
    with pytest.raises(ConfigError, match="path.laps"):
        load_scenario("sine_pf", ["path.laps=2"])


def test_default_duration_is_the_whole_path():
    s = load_scenario("circle_force")
    assert s.simulation.duration is None
    assert s.duration_s == pytest.approx(2 * math.pi / 0.4 * 1.05 + 1.0, abs=1e-3)
    assert load_scenario("circle_force", ["simulation.duration=2"]).duration_s == 2.0
    with pytest.raises(ConfigError, match="simulation.duration"):
        load_scenario("circle_pf", ["controller.theta_dot_bounds=[0, 0]"])
