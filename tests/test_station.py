"""The station and the controller on a script's own builder."""

from __future__ import annotations

import numpy as np
import pytest
from _diagrams import build_station_diagram
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.admittance import Admittance, make_admittance
from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import add_controller, add_loggers, make_diagram
from mpfc_drake.simulate import simulate
from mpfc_drake.station import STATION_OUTPUTS, add_station
from mpfc_drake.systems.controller_base import DIAGNOSTICS

DURATION_S = 0.15


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("circle_force", ["controller.solver=rti"])


def test_station_ports_and_default_context_is_the_start(scenario):
    diagram, station, controller = build_station_diagram(scenario)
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
    diagram, _, _ = build_station_diagram(scenario)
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
    diagram, _, _ = build_station_diagram(scenario, admittance=nominal)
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
    build_station_diagram(scenario)
    assert repr(scenario) == before
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    with pytest.raises(ValueError, match="not both"):
        add_controller(builder, scenario, station, controller=object(),
                       admittance=make_admittance(scenario))


# -- the station's speed: compiled or closed-form pieces, the same physics ---------

def test_closed_form_tool_kinematics_is_pinocchio():
    from mpfc_drake.robot import PlanarToolKinematics, RobotModel

    rng = np.random.default_rng(3)
    for tool_length in (0.0, 0.06, 0.2):
        robot = RobotModel(tool_length)
        kin = PlanarToolKinematics(robot)
        for q in rng.uniform(-2.5, 2.5, (50, 2)):
            y, J = kin.position_jacobian(q)
            np.testing.assert_allclose(y, robot.tool_position(q), rtol=0, atol=1e-13)
            np.testing.assert_allclose(J, robot.tool_jacobian(q), rtol=0, atol=1e-13)


@pytest.mark.parametrize("overrides", [
    [], ["environment.kind=ball", "environment.radius_variation=0.002", "path.laps=2"]])
def test_closed_form_circle_contact_is_the_generic_nearest_point(overrides):
    """On a whole-lap circle the environment skips Path.nearest (2.28) and the numpy frame:
    the same y, J, force and depth as the generic route, in and out of contact."""
    from mpfc_drake.station import Station

    station = Station(load_scenario("circle_force", ["environment.friction=0.3",
                                                     "environment.damping=20.0", *overrides]))
    fast = station.environment
    generic = Station(station.scenario).environment
    assert fast.environment._circle is not None
    generic.environment._circle = None  # the generic route: Path.nearest and the numpy frame
    rng = np.random.default_rng(4)
    depths = []
    for _ in range(200):
        q = station.q0 + rng.normal(0.0, 0.02, 2)
        v, t = rng.normal(0.0, 0.2, 2), float(rng.uniform(0.0, 5.0))
        a, b = fast.evaluate(q, v, t), generic.evaluate(q, v, t)
        for x, z in zip(a, b, strict=True):
            np.testing.assert_allclose(x, z, rtol=0, atol=1e-9)
        depths.append(a[3])
    assert min(depths) < 0.0 < max(depths)  # both sides of the surface were tried


def test_fri_in_compiled_code_is_the_pinocchio_gravity():
    from pydrake.multibody.plant import MultibodyPlant

    from mpfc_drake.robot import RobotModel, add_robot
    from mpfc_drake.systems.fri import FriGravityCompensation, FriGravityCompensationDiagram

    plant = MultibodyPlant(0.0)
    add_robot(plant, 0.06, collision=False)
    plant.Finalize()
    drake_fri = FriGravityCompensationDiagram(plant)
    python_fri = FriGravityCompensation(RobotModel(0.06))
    rng = np.random.default_rng(5)
    for q in rng.uniform(-2.0, 2.0, (20, 2)):
        x, u = np.concatenate([q, rng.normal(size=2)]), rng.normal(size=2)
        out = []
        for fri in (drake_fri, python_fri):
            context = fri.CreateDefaultContext()
            fri.GetInputPort("u").FixValue(context, u)
            fri.GetInputPort("state").FixValue(context, x)
            out.append(fri.GetOutputPort("tau").Eval(context))
        np.testing.assert_allclose(out[0], out[1], rtol=0, atol=1e-12)
        assert np.linalg.norm(out[0] - u) > 0.1  # g(q) is there


def test_station_arm_without_gravity_is_the_plant_with_its_fri():
    """The station's plant (gravity off: the FRI's exact g(q) cancels it) has the time
    derivatives of a plant with gravity behind FriGravityCompensationDiagram, for the same u
    and applied generalized force."""
    from pydrake.multibody.plant import MultibodyPlant

    from mpfc_drake.robot import add_robot
    from mpfc_drake.station import Station
    from mpfc_drake.systems.fri import FriGravityCompensationDiagram

    station = Station(load_scenario("circle_force"))
    fri_plant = MultibodyPlant(0.0)
    add_robot(fri_plant, station.scenario.robot.tool_length, collision=False)
    fri_plant.Finalize()
    fri = FriGravityCompensationDiagram(fri_plant)
    fri_context = fri.CreateDefaultContext()
    contexts = (station.plant.CreateDefaultContext(), fri_plant.CreateDefaultContext())
    rng = np.random.default_rng(7)
    gravity = 0.0
    for _ in range(20):
        x, u, tau_ext = rng.uniform(-2.0, 2.0, 4), rng.normal(size=2), rng.normal(size=2)
        fri.GetInputPort("u").FixValue(fri_context, u)
        fri.GetInputPort("state").FixValue(fri_context, x)
        tau = (u, fri.GetOutputPort("tau").Eval(fri_context))
        xdot = []
        for plant, context, actuation in zip((station.plant, fri_plant), contexts, tau,
                                             strict=True):
            plant.SetPositionsAndVelocities(context, x)
            plant.get_actuation_input_port().FixValue(context, actuation)
            plant.get_applied_generalized_force_input_port().FixValue(context, tau_ext)
            xdot.append(plant.EvalTimeDerivatives(context).CopyToVector())
        np.testing.assert_allclose(xdot[0], xdot[1], rtol=0, atol=1e-10)
        gravity = max(gravity, float(np.abs(tau[1] - u).max()))
    assert gravity > 1.0  # [N m]: the FRI did compensate a gravity torque


def test_robot_collision_geometry_only_for_drake_contact():
    from mpfc_drake.station import Station

    assert Station(load_scenario("circle_force")).plant.num_collision_geometries() == 0
    assert Station(load_scenario("impedance_wall_drake")).plant.num_collision_geometries() > 0


@pytest.mark.parametrize("name, stages", [("circle_pf", False), ("circle_force", True)])
def test_force_law_runs_at_the_stages_only_with_a_surface(name, stages):
    """Without a surface the environment's J^T f is not wired into the plant: its force law
    runs only when a logger or the sensor samples (once a period), not at every stage."""
    scenario = load_scenario(name)
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    simulator = Simulator(builder.Build())
    # A torque that moves the arm: at rest every stage would see the same state (and the
    # force law's memo would serve them all, test_force_law_at_rest_evaluated_once).
    station.GetInputPort("u").FixValue(station.GetMyContextFromRoot(simulator.get_context()),
                                       np.array([0.5, -0.3]))
    simulator.AdvanceTo(0.03)
    periods = 0.03 / scenario.controller.period
    per_period = station.environment.num_contact_evaluations / periods
    assert (per_period >= 2.0) if stages else (per_period <= 1.5)


@pytest.mark.parametrize("overrides, once", [
    ([], True),  # f_n(delta, delta'): the stages of an arm at rest share one evaluation
    (["environment.stiffness_amplitude=1000", "environment.stiffness_frequency=2"], False),
    (["faults=[{kind: contact_loss, start: 0.01, duration: 0.01}]"], False),
    ("append a window", False),  # a script's window, added in place after the build
])
def test_force_law_at_rest_evaluated_once(overrides, once):
    """The force law's memo is keyed by (q, v) and, only when the force depends on time
    (a time-varying stiffness, a contact-loss window), by t as well."""
    scenario = load_scenario("circle_force", [] if isinstance(overrides, str) else overrides)
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    if isinstance(overrides, str):
        station.environment.contact_loss_windows.append((0.01, 0.02))
    simulator = Simulator(builder.Build())
    station.GetInputPort("u").FixValue(station.GetMyContextFromRoot(simulator.get_context()),
                                       np.zeros(2))
    simulator.AdvanceTo(0.03)
    n = station.environment.num_contact_evaluations
    assert (n == 1) if once else (n > 0.03 / scenario.controller.period)


def test_force_law_evaluated_once_per_state():
    """The environment's four outputs share one force-law evaluation per (q, v, t), and its
    J^T f is that of its contact force."""
    scenario = load_scenario("circle_force")
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    env = station.environment
    env_context = env.GetMyContextFromRoot(context)
    plant_context = station.plant.GetMyContextFromRoot(context)
    q = station.q0 + np.array([0.0, -0.01])  # pressed into the surface
    station.plant.SetPositions(plant_context, q)
    station.plant.SetVelocities(plant_context, np.array([0.1, -0.2]))
    before = env.num_contact_evaluations
    outputs = {name: env.GetOutputPort(name).Eval(env_context).copy() for name in
               ("generalized_force", "contact_force", "tool_position", "penetration")}
    assert env.num_contact_evaluations == before + 1
    assert outputs["penetration"][0] > 0.0 and np.linalg.norm(outputs["contact_force"]) > 1.0
    J = station.task.robot.tool_jacobian(q)
    assert np.allclose(outputs["generalized_force"], J.T @ outputs["contact_force"],
                       rtol=1e-12, atol=1e-12)
    station.plant.SetVelocities(plant_context, np.array([0.1, -0.3]))  # another state
    env.GetOutputPort("generalized_force").Eval(env_context)
    assert env.num_contact_evaluations == before + 2


def test_one_sink_logs_what_a_logger_a_signal_logs(scenario):
    """add_loggers(one_sink=True) (make_diagram's) records the same rows at the same times as
    one VectorLogSink a signal, and simulate(diagram) reads either."""
    logs = {}
    for one_sink in (False, True):
        builder = DiagramBuilder()
        station = add_station(builder, scenario)
        controller = add_controller(builder, scenario, station)
        loggers = add_loggers(builder, station, controller, one_sink=one_sink)
        assert set(loggers) == {"state", "x_est", "u", "reference", "diagnostics", "y",
                                "f_contact", "f_measured"}
        diagram = builder.Build()
        n_sinks = sum(s.get_name().startswith("log_") for s in diagram.GetSystems())
        assert n_sinks == (2 if one_sink else len(loggers))  # the multiplexer and its sink
        simulator = Simulator(diagram)
        simulator.AdvanceTo(DURATION_S)
        context = simulator.get_context()
        logs[one_sink] = {n: (lg.FindLog(context).sample_times(), lg.FindLog(context).data())
                          for n, lg in loggers.items()}
        run = simulate(diagram, duration=DURATION_S)
        logs[one_sink, "run"] = run.log
    timings = [DIAGNOSTICS.index("solve_time"), DIAGNOSTICS.index("feedback_time")]
    for name, (times, data) in logs[False].items():
        np.testing.assert_array_equal(logs[True][name][0], times)
        other = logs[True][name][1]
        if name == "diagnostics":  # the wall-clock rows differ run by run
            data, other = np.delete(data, timings, axis=0), np.delete(other, timings, axis=0)
        np.testing.assert_array_equal(other, data, err_msg=name)
    assert logs[False]["state"][1].shape == (4, int(round(DURATION_S / 0.003)) + 1)
    run_a, run_b = logs[False, "run"], logs[True, "run"]
    assert run_a.keys() == run_b.keys()
    for key in run_a:
        if key not in ("solve_time", "feedback_time"):
            np.testing.assert_array_equal(run_a[key], run_b[key], err_msg=key)


def _reference_contact(env, q1, q2, v1, v2, t):
    """The force law as its generic route computes it: Path.nearest (2.28) with 100 samples,
    the numpy frame, surface_offset and ContactLaw.normal_force (3.9, 3.24), friction (3.10)."""
    import math

    wall = env.environment
    y1, y2, j11, j12, j21, j22 = wall._kinematics.scalar(q1, q2)
    y, J = (y1, y2), ((j11, j12), (j21, j22))
    path, c, side = wall._path, env._config, wall._side
    theta = path.nearest((y1, y2), samples=100)
    p, tan, n = path.position(theta), path.tangent(theta), path.normal(theta)
    delta = side * (n[0] * (y1 - p[0]) + n[1] * (y2 - p[1])) - env.surface_offset(theta)
    if delta <= 0.0:
        return y, J, (0.0, 0.0), delta
    yd1, yd2 = j11 * v1 + j12 * v2, j21 * v1 + j22 * v2
    fn = env._law.normal_force(delta, side * (n[0] * yd1 + n[1] * yd2), t)
    ft = c.friction * fn * math.tanh((tan[0] * yd1 + tan[1] * yd2)
                                     / c.friction_smoothing_velocity) if c.friction else 0.0
    return y, J, (-side * fn * n[0] - ft * tan[0], -side * fn * n[1] - ft * tan[1]), delta


@pytest.mark.parametrize("name, overrides", [
    ("circle_force", ["environment.damping=20.0", "environment.friction=0.3",
                      "path.theta_max=-1.0"]),  # not whole laps: the generic frame
    ("ball_nominal", []),  # a part of a circle, the depth table, radius variation
    ("impedance_wall", ["environment.damping=30.0"]),  # a line
    ("sine_force", []),
    ("varying_stiffness", []),  # stiffness varying in time
    ("circle_force", ["environment.kind=hunt_crossley", "environment.damping=5.0",
                      "path.theta_max=-1.0"]),
])
def test_stage_fast_paths_are_the_generic_force_law_to_the_bit(name, overrides):
    """The stages' shortcuts (a precomputed first guess of the nearest point, Python floats,
    a line's constant frame, the constant Kelvin-Voigt law) change no bit of the force."""
    from mpfc_drake.station import Station

    station = Station(load_scenario(name, overrides))
    env, station_q0 = station.environment, station.q0
    env.environment._circle = None  # a whole-lap circle's closed form has its own test (above)
    rng = np.random.default_rng(7)
    depths = []
    for _ in range(100):
        q1, q2 = (station_q0 + rng.normal(0.0, 0.01, 2)).tolist()
        v1, v2 = rng.normal(0.0, 0.2, 2).tolist()
        t = float(rng.uniform(0.0, 5.0))
        got = env.environment.contact([q1, q2, v1, v2], t, env._law, env._config, True)
        want = _reference_contact(env, q1, q2, v1, v2, t)
        assert got == want
        depths.append(got[-1])
    assert min(depths) < 0.0 < max(depths)  # in and out of contact
