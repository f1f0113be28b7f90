"""One LWR IV, two sets of active joints (robot.Arm): the planar configuration is the
seven-joint arm with joints 1, 3, 5, 6, 7 held at 0 (Sec. 5.1.1), and one Station class
builds either from a scenario or, for the seven joints, from its parts."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from mpfc_drake.config import load_any_scenario, load_scenario
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.robot import ARMS, PLANAR_ARM, SEVEN_JOINT_ARM, PinocchioArm, add_robot
from mpfc_drake.station import STATION_OUTPUTS, Station

#: The planar joints' indices among the seven (joints 2 and 4).
PLANAR_IN_SEVEN = [1, 3]


def test_each_arm_moves_exactly_its_active_joints():
    for arm in ARMS.values():
        plant = MultibodyPlant(0.0)
        add_robot(plant, 0.06, collision=False, urdf=arm.urdf)
        plant.Finalize()
        assert plant.num_positions() == plant.num_actuators() == len(arm.active_joints)
        moving = [plant.get_joint_actuator(a).joint().name()
                  for a in plant.GetJointActuatorIndices()]
        assert tuple(moving) == arm.active_joints


def test_the_planar_arm_is_the_seven_joint_arm_with_the_others_fixed():
    """M(q) and g(q) (5.1) of the planar model are the seven-joint model's rows and columns
    of joints 2 and 4 with the other joints at 0."""
    planar = PinocchioArm(PLANAR_ARM.urdf, 0.06)
    seven = PinocchioArm(SEVEN_JOINT_ARM.urdf, 0.06)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-1.5, 1.5, (5, 2)):
        q7 = np.zeros(7)
        q7[PLANAR_IN_SEVEN] = q
        block = np.ix_(PLANAR_IN_SEVEN, PLANAR_IN_SEVEN)
        np.testing.assert_allclose(planar.mass_matrix(q), seven.mass_matrix(q7)[block],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(planar.gravity(q), seven.gravity(q7)[PLANAR_IN_SEVEN],
                                   rtol=0, atol=1e-10)
    assert abs(seven.gravity(np.array([0, 0.5, 0, 0.5, 0, 0, 0]))).max() > 1.0  # not 0 = 0


@pytest.mark.parametrize("name", ["circle_force", "lwr7_table_binormal"])
def test_one_station_class_serves_both_arms(name):
    station = Station(load_any_scenario(name))
    n, m = len(station.arm.active_joints), station.arm.task_dimension
    assert n == {"circle_force": 2, "lwr7_table_binormal": 7}[name]
    assert m == {"circle_force": 2, "lwr7_table_binormal": 3}[name]
    assert {station.get_output_port(i).get_name() for i in range(station.num_output_ports())
            } == set(STATION_OUTPUTS)
    sizes = {p: station.GetOutputPort(p).size() for p in STATION_OUTPUTS}
    assert sizes == {"state": 2 * n, "estimated_state": 2 * n, "measured_force": m,
                     "contact_force": m, "tool_position": m}
    assert station.GetInputPort("u").size() == n


def test_the_seven_joint_station_from_its_parts_is_the_scenarios():
    """Lwr7Station(surface, environment, q0, ...) and Station(scenario): the same
    derivatives of the arm at the start under the same torque."""
    scenario = load_scenario("lwr7_table_binormal")
    whole = Station(scenario)
    task = whole.task
    parts = Lwr7Station(task.surface, scenario.environment, q0=task.q0,
                        tool_length=scenario.robot.tool_length,
                        plant_config=scenario.simulation.plant,
                        period_s=scenario.controller.period)
    u = np.linspace(-2.0, 2.0, 7)
    out = []
    for station in (whole, parts):
        context = station.CreateDefaultContext()
        station.GetInputPort("u").FixValue(context, u)
        derivatives = station.AllocateTimeDerivatives()
        station.CalcTimeDerivatives(context, derivatives)
        out.append(derivatives.CopyToVector())
    assert np.abs(out[0]).max() > 0.0
    np.testing.assert_array_equal(out[0], out[1])
