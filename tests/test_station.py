"""The station and the controller on a script's own builder (issue 13)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.admittance import Admittance, make_admittance
from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import add_controller, add_loggers, make_diagram
from mpfc_drake.simulate import simulate
from mpfc_drake.station import STATION_OUTPUTS, add_station

DURATION_S = 0.15


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("circle_force", ["controller.solver=rti"])


def _build(scenario, **controller_kwargs):
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    controller = add_controller(builder, scenario, station, **controller_kwargs)
    add_loggers(builder, station, controller)
    return builder.Build(), station, controller


def test_station_ports_and_default_context_is_the_start(scenario):
    diagram, station, controller = _build(scenario)
    assert station.num_input_ports() == 1 and station.HasInputPort("u")
    assert {station.get_output_port(i).get_name()
            for i in range(station.num_output_ports())} == set(STATION_OUTPUTS)
    context = diagram.CreateDefaultContext()
    q = station.plant.GetPositions(station.plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(q, station.q0, atol=0)
    assert np.linalg.norm(q) > 0.1  # not the plant's q = 0
    ref = controller.GetOutputPort("reference").Eval(controller.GetMyContextFromRoot(context))
    assert ref[0] == pytest.approx(station.theta0, abs=0)
    # The tool starts on the path at theta0 (the nearest point, (2.28)).
    y = station.GetOutputPort("tool_position").Eval(station.GetMyContextFromRoot(context))
    np.testing.assert_allclose(y, station.task.path.position(station.theta0), atol=1e-9)


def test_simulate_diagram_is_simulate_scenario(scenario):
    diagram, _, _ = _build(scenario)
    mine = simulate(diagram, duration=DURATION_S)
    cli = simulate(scenario, duration=DURATION_S)
    steps = round(DURATION_S / scenario.controller.period)
    assert len(mine.log["t"]) == len(cli.log["t"]) == steps + 1  # t_0 .. t_steps
    for key in ("q", "v", "u", "theta", "gamma", "f_measured"):
        np.testing.assert_array_equal(mine.log[key], cli.log[key], err_msg=key)
    # And Simulator(diagram) alone starts where simulate does.
    sim = Simulator(diagram)
    sim.AdvanceTo(0.0)
    plant = mine.parts.plant
    q0 = plant.GetPositions(plant.GetMyContextFromRoot(sim.get_context()))
    np.testing.assert_array_equal(q0, mine.log["q"][0])


def test_an_admittance_object_is_the_scenario_kind(scenario):
    """Admittance.zero_stiffness(...) passed in gives the run of admittance.kind=zero_stiffness
    (and make_admittance builds the same object)."""
    a = make_admittance(scenario)
    assert a.kind == "zero_stiffness"
    mine = Admittance.zero_stiffness(a.mass_kg, a.damping_N_s_per_m, a.desired_force_N)
    assert mine == a
    nominal_scn = load_scenario("circle_force", ["controller.solver=rti",
                                                 "admittance.kind=nominal",
                                                 "admittance.stiffness=5000"])
    n = make_admittance(nominal_scn)
    nominal = Admittance.nominal(n.mass_kg, n.damping_N_s_per_m, 5000.0, n.desired_force_N,
                                 nominal_scn.assumed_stiffness)
    assert nominal == n
    diagram, _, _ = _build(scenario, admittance=nominal)
    passed = simulate(diagram, duration=DURATION_S)
    by_key = simulate(nominal_scn, duration=DURATION_S)
    np.testing.assert_array_equal(passed.log["gamma"], by_key.log["gamma"])
    assert np.max(np.abs(passed.log["gamma"] - simulate(scenario, duration=DURATION_S)
                         .log["gamma"])) > 1e-6  # and nominal differs from zero stiffness


def test_two_arms_in_one_diagram(scenario):
    builder = DiagramBuilder()
    other = load_scenario("circle_pf", ["controller.solver=rti"])
    arms = []
    for name, scn in (("arm_a", scenario), ("arm_b", other)):
        station = add_station(builder, scn, name=name)
        controller = add_controller(builder, scn, station, name=f"{name}_controller")
        add_loggers(builder, station, controller, prefix=f"{name}_log_")
        arms.append((station, scn))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(DURATION_S)
    for station, scn in arms:
        alone = make_diagram(scn)
        sim_alone = Simulator(alone.diagram)
        sim_alone.AdvanceTo(DURATION_S)
        q = station.plant.GetPositions(station.plant.GetMyContextFromRoot(sim.get_context()))
        q_alone = alone.plant.GetPositions(alone.plant.GetMyContextFromRoot(
            sim_alone.get_context()))
        np.testing.assert_allclose(q, q_alone, atol=1e-9)


def test_scenario_is_not_mutated_and_bad_controller_wiring_is_refused(scenario):
    before = repr(scenario)
    _build(scenario)
    assert repr(scenario) == before
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    with pytest.raises(ValueError, match="not both"):
        add_controller(builder, scenario, station, controller=object(),
                       admittance=make_admittance(scenario))
