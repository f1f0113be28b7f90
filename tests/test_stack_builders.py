"""The public builders (add_station, add_controller, add_loggers, simulate, load_scenario)
on either arm: the scenario's arm picks the station and the controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _diagrams import build_station_diagram
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.admittance import make_admittance
from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import add_controller, add_station
from mpfc_drake.robot import SEVEN_JOINT_ARM
from mpfc_drake.simulate import simulate

DURATION_S = 0.06
#: The log's wall-clock fields [s] (differ from run to run).
TIMINGS = ("solve_time", "feedback_time")


@pytest.fixture(scope="module")
def table():
    return load_scenario("lwr7_table_binormal", ["controller.solver=rti"])


def test_seven_joint_station_and_controller_from_the_public_builders(table):
    diagram, station, controller = build_station_diagram(table)
    assert station.arm is SEVEN_JOINT_ARM and station.q0.shape == (7,)
    assert station.num_input_ports() == 1 and station.get_input_port(0).size() == 7
    assert controller.get_input_port(0).size() == 14
    context = station.GetMyContextFromRoot(diagram.CreateDefaultContext())
    # the tool starts on the path at theta0
    np.testing.assert_allclose(station.GetOutputPort("tool_position").Eval(context),
                               station.task.path.position(station.theta0), atol=1e-6)


def test_seven_joint_simulate_diagram_is_simulate_scenario(table):
    diagram, _, _ = build_station_diagram(table)
    mine = simulate(diagram, duration=DURATION_S)
    whole = simulate(table, duration=DURATION_S)
    assert mine.log.keys() == whole.log.keys()
    assert len(mine.log["t"]) == round(DURATION_S / table.controller.period) + 1
    for key, value in whole.log.items():
        if key not in TIMINGS:
            np.testing.assert_array_equal(mine.log[key], value, err_msg=key)
    assert mine.summary["status"] == whole.summary["status"]


def test_seven_joint_admittance_passed_in_replaces_the_scenario_law(table):
    law = make_admittance(table)
    same = simulate(build_station_diagram(table, admittance=dataclasses.replace(law))[0],
                    duration=DURATION_S)
    whole = simulate(table, duration=DURATION_S)
    np.testing.assert_array_equal(same.log["u"], whole.log["u"])
    stiffer = dataclasses.replace(law, damping_N_s_per_m=4.0 * law.damping_N_s_per_m)
    changed = simulate(build_station_diagram(table, admittance=stiffer)[0], duration=DURATION_S)
    assert np.abs(changed.log["gamma"] - whole.log["gamma"]).max() > 0.0


def test_controller_and_admittance_together_refused(table):
    builder = DiagramBuilder()
    station = add_station(builder, table)
    with pytest.raises(ValueError, match="not both"):
        add_controller(builder, table, station, controller=object(),
                       admittance=make_admittance(table))
