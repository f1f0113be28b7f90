"""Cross-check of the analytic spring wall against Drake's own compliant point contact.

impedance_wall (PathSurfaceEnvironment, Kelvin-Voigt 3.9) and impedance_wall_drake
(MultibodyPlant point contact on a box, systems/drake_contact.py) are the same study; with
the pure impedance law (no force integral) the steady force F_d k_e / (k_e + K_d) depends on
the environment's stiffness, so the two agree only if Drake's wall has the right stiffness
and position.
"""

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.diagram import make_diagram
from mpfc_drake.metrics import exerted_force
from mpfc_drake.paths import make_path
from mpfc_drake.robot import RobotModel, add_robot
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.drake_contact import (
    add_drake_point_contact_wall,
    add_tool_contact_force_output,
)

DURATION = 1.5
PURE_IMPEDANCE = ["controller.impedance_force_gain=0"]


def _steady_force(name: str, overrides=()) -> tuple[float, object]:
    scenario = load_scenario(name, PURE_IMPEDANCE + list(overrides))
    result = simulate(scenario, DURATION)
    log = result.log
    force = exerted_force(log, result.parts.direction)
    last = log["t"] >= log["t"][-1] - 0.2 * (log["t"][-1] - log["t"][0])
    # The direct reading of the log agrees: the force on the tool is -f along n.
    n = result.parts.path.normal(log["theta"][last])
    assert np.allclose(force[last], -np.sum(n * log["f_contact"][last], axis=1))
    return float(np.mean(force[last])), scenario


@pytest.fixture(scope="module")
def steady_forces():
    f_spring, s = _steady_force("impedance_wall")
    f_drake, s_drake = _steady_force("impedance_wall_drake")
    return f_spring, f_drake, s, s_drake


def test_scenarios_are_twins():
    a, b = load_scenario("impedance_wall"), load_scenario("impedance_wall_drake")
    assert a.environment.kind == "spring" and b.environment.kind == "drake_point"
    assert b.simulation.plant_time_step > 0
    for section in ("path", "controller", "admittance", "robot", "force_sensor"):
        assert getattr(a, section) == getattr(b, section), section
    assert a.environment.stiffness == b.environment.stiffness
    assert a.environment.side == b.environment.side


def test_drake_point_contact_matches_spring_wall(steady_forces):
    f_spring, f_drake, s, _ = steady_forces
    k_e, K_d, F_d = (s.environment.stiffness, s.controller.impedance_stiffness,
                     s.admittance.desired_force)
    formula = F_d * k_e / (k_e + K_d)  # pure impedance in steady state (3.16)
    assert f_spring == pytest.approx(formula, rel=1e-3)
    assert f_drake == pytest.approx(formula, rel=1e-2)
    # 2 % is sensitive to the stiffness: a wall of half of it (two k_e geometries combined
    # in series) would give 5.56 N instead of 7.14 N.
    assert abs(f_drake - f_spring) / f_spring < 0.02


def _static_contact(depth: float, stiffness: float = 5e3, tool_length: float = 0.0):
    """Force on the tool with the tool point ``depth`` past the wall (continuous plant)."""
    scenario = load_scenario("impedance_wall_drake", [f"environment.stiffness={stiffness}",
                                                      f"robot.tool_length={tool_length}"])
    path = make_path(scenario.path)
    robot = RobotModel(scenario.robot.tool_length)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    add_robot(plant, scenario.robot.tool_length)
    add_drake_point_contact_wall(plant, scene_graph, path, scenario.environment)
    plant.Finalize()
    port = add_tool_contact_force_output(builder, plant, robot)
    results_port = plant.get_contact_results_output_port()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(plant_context, np.zeros(2))
    theta = -2.0
    m = scenario.environment.side * path.normal(theta)
    y = path.position(theta) + m * depth
    plant.SetPositions(plant_context, robot.inverse_kinematics(y, scenario.robot.elbow))
    f = port.Eval(port.get_system().GetMyContextFromRoot(context))
    results = results_port.Eval(plant_context)
    return f, m, results


@pytest.mark.parametrize("depth, stiffness, tool_length", [
    (1e-3, 5e3, 0.0), (3e-3, 5e3, 0.0), (2e-3, 2e4, 0.0), (2e-3, 5e3, 0.05)])
def test_static_wall_force_is_stiffness_times_depth(depth, stiffness, tool_length):
    """Wall face at the path (sphere radius accounted for), combined stiffness k_e, the
    sphere at the tool tip: f = -k_e delta side n, as PathSurfaceEnvironment's spring."""
    f, m, results = _static_contact(depth, stiffness, tool_length)
    assert results.num_point_pair_contacts() == 1  # only the tool sphere touches the wall
    assert np.allclose(f, -stiffness * depth * m, rtol=1e-6, atol=1e-9)


def test_no_contact_off_the_wall():
    f, _, results = _static_contact(-1e-3)
    assert results.num_point_pair_contacts() == 0
    assert np.all(f == 0.0)


def test_drake_point_needs_a_line():
    with pytest.raises(ConfigError, match="environment.kind"):
        load_scenario("impedance_circle", ["environment.kind=drake_point"])


def test_drake_diagram_logs_drake_contact_force():
    parts = make_diagram(load_scenario("impedance_wall_drake"))
    names = [s.get_name() for s in parts.station.GetSystems()]  # inside the station
    assert "drake_contact_force" in names
