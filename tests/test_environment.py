"""One contact block for every surface: the path-shaped wall of the planar arm and the ball
and table of the seven-joint arm share ToolContact's ports, its memo and its contact-loss
windows; each surface's force is its law along its normal (3.9, 3.10)."""

import numpy as np
import pytest
from _paths import task_ball, task_ball_circle
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.config import EnvironmentConfig, load_scenario
from mpfc_drake.lwr7.paths import task_table
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.station import add_station
from mpfc_drake.systems.environment import (
    ContactLaw,
    PathSurfaceEnvironment,
    SurfaceContact,
    ToolContact,
)
from mpfc_drake.task import make_task

PORTS = ("generalized_force", "contact_force", "tool_position", "penetration")


def _blocks():
    """(block, q pressed 2 mm into its surface, outward normal at the tool) for the wall of
    circle_force and the ball and table of the seven-joint tasks."""
    scenario = load_scenario("circle_force")
    task = make_task(scenario)
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    wall = PathSurfaceEnvironment(task.robot, task.path, scenario.environment)
    q_wall = station.q0 + np.array([0.0, -0.01])
    robot = Lwr7Model()
    law = EnvironmentConfig(kind="spring", stiffness=5000.0, damping=200.0, friction=0.2)
    ball, on_ball = task_ball(), task_ball_circle().position(-1.0)
    out = [(wall, q_wall)]
    for surface, point in ((task_table(), np.array([0.45, 0.0, 0.248])),
                           (ball, on_ball - 0.002 * ball.outward_normal(on_ball))):
        q = robot.inverse_kinematics(point, POSTURE_RAD)
        out.append((SurfaceContact(robot, surface, law), q))
    return out


def test_the_wall_the_ball_and_the_table_are_one_block_with_the_same_ports():
    sizes = []
    for block, q in _blocks():
        assert type(block) is ToolContact and block.has_surface
        n = len(q)
        assert [block.get_output_port(i).get_name() for i in range(4)] == list(PORTS)
        assert block.GetInputPort("state").size() == 2 * n
        assert block.GetOutputPort("generalized_force").size() == n
        sizes.append(block.GetOutputPort("contact_force").size())
        y, J, f, delta = block.evaluate(q, np.zeros(n), 0.0)
        assert delta > 0.0 and np.linalg.norm(f) > 1.0  # pressed in: a force
        assert J.shape == (len(y), n) and f.shape == y.shape
    assert sizes == [2, 3, 3]  # the path plane, the base frame


@pytest.mark.parametrize("index", [1, 2])
def test_a_solid_surface_pushes_along_its_normal_with_its_law(index):
    """At rest f = f_n(delta, 0) N (3.9); sliding adds friction -mu f_n tanh(|v_t|/v_s) v_t
    / |v_t| (3.10) across N; J^T f is the generalized force."""
    block, q = _blocks()[index]
    surface = block.environment.surface
    y, J, f, delta = block.evaluate(q, np.zeros(7), 0.0)
    N = surface.outward_normal(y)
    np.testing.assert_allclose(delta, surface.penetration(y), rtol=0, atol=0)
    fn = ContactLaw(block._config).normal_force(delta, 0.0, 0.0)
    np.testing.assert_allclose(f, fn * N, rtol=1e-14, atol=1e-12)
    v = np.linalg.pinv(J) @ np.cross(N, [0.0, 1.0, 0.0])  # tool sliding along the surface
    y, J, f, delta = block.evaluate(q, v, 0.0)
    ydot = J @ v
    vt = ydot - (N @ ydot) * N
    fn = ContactLaw(block._config).normal_force(delta, -N @ ydot, 0.0)
    friction = f - fn * N
    c = block._config
    expected = -c.friction * fn * np.tanh(np.linalg.norm(vt) / c.friction_smoothing_velocity)
    np.testing.assert_allclose(friction, expected * vt / np.linalg.norm(vt), atol=1e-12)
    assert abs(friction @ N) < 1e-12


def test_contact_loss_windows_of_the_constructor_take_the_surface_away():
    """In a window [start, end) the surface is gone: no force, delta -1; outside it the
    same state presses again. The windows also key the memo by time."""
    robot = Lwr7Model()
    law = EnvironmentConfig(kind="spring", stiffness=5000.0)
    q = robot.inverse_kinematics(np.array([0.45, 0.0, 0.248]), POSTURE_RAD)
    block = SurfaceContact(robot, task_table(), law, contact_loss_windows=[(0.1, 0.2)])
    v = np.zeros(7)
    inside, before, after = (block.evaluate(q, v, t) for t in (0.15, 0.05, 0.2))
    assert inside[3] == -1.0 and not np.any(inside[2])
    assert before[3] > 0.0 and after[3] > 0.0
    np.testing.assert_array_equal(before[2], after[2])
    assert block.num_contact_evaluations == 3


def test_each_block_outputs_j_transpose_f_of_its_context():
    """Every block's generalized_force is J(q)^T contact_force [N m] of its context's state,
    one force-law evaluation serving the four ports; two contexts of one block at two states,
    read in turn, each get their own (the memo is keyed by the state it was evaluated at)."""
    rng = np.random.default_rng(11)
    for block, q in _blocks():
        n = len(q)
        states = [np.concatenate([q, rng.normal(0.0, 0.01, n)]) for _ in range(2)]
        contexts = [block.CreateDefaultContext() for _ in states]
        for _ in range(2):  # in turn: each context after the other's evaluation
            for context, x in zip(contexts, states, strict=True):
                block.GetInputPort("state").FixValue(context, x)  # Drake's cache stale
                before = block.num_contact_evaluations
                out = {name: block.GetOutputPort(name).Eval(context).copy() for name in PORTS}
                assert block.num_contact_evaluations == before + 1
                _, J, f, delta = block.evaluate(x[:n], x[n:], 0.0)
                assert out["penetration"][0] == delta > 0.0
                np.testing.assert_array_equal(out["contact_force"], f)
                np.testing.assert_allclose(out["generalized_force"], J.T @ f, rtol=1e-13,
                                           atol=1e-12)
                assert np.linalg.norm(out["generalized_force"]) > 0.1
