"""The seven-joint LWR IV: its cited joint limits, Drake and Pinocchio agreeing, the FRI's g(q),
inverse kinematics."""

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from mpfc_drake.config import ConfigError
from mpfc_drake.lwr7.robot import JOINTS, POSTURE_RAD, Lwr7Model
from mpfc_drake.robot import SEVEN_JOINT_ARM, TOOL_FRAME, add_robot

# KUKA's LWR IV limits as stated in CentroEPiaggio/kuka-lwr lwr_description/model/
# kuka_lwr.urdf.xacro @ 464d48c (the reference the URDF must reproduce).
SOURCE_POSITION_DEG = [170, 120, 170, 120, 170, 120, 170]
SOURCE_VELOCITY_DEG_S = [110, 110, 128, 128, 204, 184, 184]
SOURCE_EFFORT_N_M = [176, 176, 100, 100, 100, 38, 38]


@pytest.fixture(scope="module")
def robot():
    return Lwr7Model(tool_length=0.05)


def test_joint_limits_are_the_cited_sources(robot):
    lim = robot.limits
    assert lim.names == JOINTS
    np.testing.assert_allclose(np.degrees(lim.upper_rad), SOURCE_POSITION_DEG, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(lim.lower_rad), -np.array(SOURCE_POSITION_DEG),
                               rtol=1e-12)
    np.testing.assert_allclose(np.degrees(lim.velocity_rad_per_s), SOURCE_VELOCITY_DEG_S,
                               rtol=1e-12)
    np.testing.assert_allclose(lim.effort_N_m, SOURCE_EFFORT_N_M, rtol=1e-12)
    assert "lwr_joint_6" in lim.table() and "184.0" in lim.table()


def test_drake_plant_and_pinocchio_agree_on_tool_point_and_gravity(robot):
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, robot.tool_length, urdf=SEVEN_JOINT_ARM.urdf)
    plant.Finalize()
    assert plant.num_positions() == 7 and plant.num_actuators() == 7
    context = plant.CreateDefaultContext()
    tip = plant.GetFrameByName(TOOL_FRAME)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(robot.limits.lower_rad, robot.limits.upper_rad)
        plant.SetPositions(context, instance, q)
        y_drake = tip.CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(robot.tool_position(q), y_drake, atol=1e-12)
        # Drake's generalized gravity force is -g(q): the FRI adds +g(q) to hold the arm
        np.testing.assert_allclose(robot.gravity(q), -plant.CalcGravityGeneralizedForces(context),
                                   rtol=1e-10, atol=1e-10)
    assert np.max(np.abs(robot.gravity(POSTURE_RAD))) > 1.0  # [N m]: gravity does matter


def test_tool_jacobian_matches_finite_differences(robot):
    q = POSTURE_RAD + 0.1
    h = 1e-6
    fd = np.column_stack([(robot.tool_position(q + h * e) - robot.tool_position(q - h * e))
                          / (2 * h) for e in np.eye(7)])
    np.testing.assert_allclose(robot.tool_jacobian(q), fd, atol=1e-9)


def test_inverse_kinematics_reaches_inside_the_limits_and_refuses_the_unreachable(robot):
    target = np.array([0.5, 0.1, 0.35])
    q = robot.inverse_kinematics(target, POSTURE_RAD)
    assert np.linalg.norm(robot.tool_position(q) - target) < 1e-10
    assert np.all(robot.limits.position_margin(q) > 0.0)
    with pytest.raises(ConfigError, match="not reachable"):
        robot.inverse_kinematics(np.array([1.5, 0.0, 0.3]), POSTURE_RAD)
    assert math.isclose(np.linalg.norm(robot.tool_position(np.zeros(7))),
                        0.31 + 0.40 + 0.39 + 0.078 + 0.05, rel_tol=1e-12)  # DH lengths + tool
