"""Scenario loading: overrides, and bad input that stops before anything is simulated."""

import pickle

import pytest
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import ExtractSimulatorConfig, GetIntegrationSchemes

from mpfc_drake.cli import main
from mpfc_drake.config import (
    INTEGRATORS,
    ConfigError,
    PathConfig,
    dump_scenario,
    load_any_scenario,
    load_scenario,
    load_yaml,
    scenario_from_dict,
    scenario_names,
)
from mpfc_drake.diagram import make_diagram
from mpfc_drake.runner import make_simulator
from mpfc_drake.station import Station


def test_every_shipped_scenario_loads():
    for name in scenario_names():
        assert load_any_scenario(name).name == name


def test_override_parses_yaml_values():
    s = load_scenario("impedance_circle", ["path.center=[0.42, 0.5]", "environment.stiffness=1e4"])
    assert s.path.center == [0.42, 0.5]
    assert s.environment.stiffness == 1e4


@pytest.mark.parametrize("override, key", [
    ("environment.stifness=3", "environment.stifness"),
    ("environment.stiffness=-5", "environment.stiffness"),
    ("force_sensor.delay_steps=2.5", "force_sensor"),
    ("force_sensor.delay_steps=-1", "force_sensor.delay_steps"),
    ("admittance.kind=strong", "admittance.kind"),
    ("controller.period=abc", "controller"),
    ("environment.surface_offset=-1e9", "environment.surface_offset"),  # the start 1e9 m deep
    ("environment.radius_variation=0.5", "environment.radius_variation"),
])
def test_bad_values_name_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_scenario("impedance_circle", [override])


def test_unknown_scenario():
    with pytest.raises(ConfigError, match="unknown scenario"):
        load_scenario("no_such_scenario")


@pytest.mark.parametrize("override", ["path.radius=0.5", "environment.stiffness=-1",
                                      "force_sensor.delay_steps=1.5"])
def test_cli_bad_input_writes_nothing(tmp_path, capsys, override):
    out = tmp_path / "run"
    rc = main(["simulate", "impedance_circle", "--duration", "0.01", "--set", override,
               "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- Drake's loader


def test_overrides_are_read_onto_the_file_with_defaults():
    """Each --set is read by yaml_load_typed onto the loaded scenario: a section given in an
    override keeps the file's other keys of that section."""
    base = load_scenario("circle_force")
    s = load_scenario("circle_force", ["admittance={desired_force: 5.0}",
                                       "controller.theta_final=-1", "controller.theta_final=null"])
    assert s.admittance.desired_force == 5.0
    assert s.admittance.kind == base.admittance.kind == "zero_stiffness"
    assert s.admittance.gamma_bounds == base.admittance.gamma_bounds == [-0.01, 0.01]
    assert s.controller.theta_final is None


def test_a_dumped_scenario_loads_back_to_itself():
    """An earlier run's scenario.yaml (dump_scenario) is a scenario file."""
    for name in ("circle_force", "adaptive_stiffness_steps", "impedance_wall_drake"):
        s = load_scenario(name, ["faults=[{kind: force_spike, start: 0.5, duration: 0.1}]"])
        again = scenario_from_dict(yaml.safe_load(dump_scenario(s)))
        assert again == s and dump_scenario(again) == dump_scenario(s)


@pytest.mark.parametrize("override, line", [
    ("admittance.estimator.force_std=abc",
     "admittance.estimator.force_std: must be a number or null, got 'abc'"),
    ("admittance.estimator.nope=1", "admittance.estimator.nope: unknown key; allowed: "),
    ("faults=[{kind: contact_loss, start: x}]", "faults[0].start: must be a number, got 'x'"),
    ("faults=[{kind: contact_loss, stop: 1}]", "faults[0].stop: unknown key"),
    ("path.points=[[0.4, 0.5], 7]", "path.points[1]: must be a list of numbers, got 7"),
    ("controller.u_bound='99'", "controller.u_bound: must be a list of numbers, got '99'"),
    ("simulation=1", "simulation: must be a mapping of keys, got 1"),
    ("_x=1", "_x: unknown key"),
    ('name="\\ud800\\udc00"', "name: must be UTF-8 text"),  # found by the hypothesis test
])
def test_drake_refusals_name_the_dotted_key(override, line):
    with pytest.raises(ConfigError) as e:
        load_scenario("circle_force", [override])
    assert str(e.value).startswith(line) and "\n" not in str(e.value)


def test_what_pydrake_does_not_refuse_is_refused_here():
    """The two hand-written guards of the loader exist because pydrake's yaml_load_typed
    accepts these (if a Drake release starts refusing them, the guards can go)."""
    assert yaml_load_typed(schema=PathConfig, data="radius: 1\nradius: 2\n").radius == 2.0
    assert yaml_load_typed(schema=PathConfig, data="center: '99'\n").center == [9.0, 9.0]
    with pytest.raises(ConfigError, match="radius: duplicate key"):
        load_yaml("radius: 1\nradius: 2\n", "x")


def test_simulation_keys_are_drakes_simulator_config():
    """simulation.integrator / max_step / accuracy reach the Simulator as Drake's
    SimulatorConfig (ApplySimulatorConfig in make_simulator)."""
    assert set(INTEGRATORS) <= set(GetIntegrationSchemes())
    s = load_scenario("impedance_wall", ["simulation.integrator=runge_kutta5",
                                         "simulation.max_step=5e-4", "simulation.accuracy=1e-7"])
    applied = ExtractSimulatorConfig(make_simulator(make_diagram(s), s))
    assert (applied.integration_scheme, applied.max_step_size, applied.accuracy) == (
        "runge_kutta5", 5e-4, 1e-7)
    assert applied.use_error_control
    assert yaml_dump_typed(applied) == yaml_dump_typed(s.simulation.simulator_config())


def test_simulation_embeds_drakes_config_types_and_keeps_the_former_keys():
    """simulation.simulator is Drake's SimulatorConfig and simulation.plant its
    MultibodyPlantConfig (the station's AddMultibodyPlant); the former keys read and write
    the same values, in files and overrides; giving both is refused naming the two."""
    from pydrake.multibody.plant import MultibodyPlantConfig
    from pydrake.systems.analysis import SimulatorConfig

    old = scenario_from_dict({"simulation": {"plant_time_step": 5e-4, "max_step": 2e-4}},
                             ["simulation.integrator=runge_kutta5"])
    new = scenario_from_dict({"simulation": {"plant": {"time_step": 5e-4},
                                             "simulator": {"max_step_size": 2e-4}}},
                             ["simulation.simulator.integration_scheme=runge_kutta5"])
    assert isinstance(new.simulation.simulator, SimulatorConfig)
    assert isinstance(new.simulation.plant, MultibodyPlantConfig)
    assert dump_scenario(old) == dump_scenario(new)
    assert (old.simulation.plant_time_step, old.simulation.max_step,
            old.simulation.integrator) == (5e-4, 2e-4, "runge_kutta5")
    again = scenario_from_dict(yaml.safe_load(dump_scenario(new)))
    assert dump_scenario(again) == dump_scenario(new)
    assert dump_scenario(pickle.loads(pickle.dumps(new))) == dump_scenario(new)
    station = Station(load_scenario("impedance_wall_drake",
                                    ["simulation.plant.discrete_contact_approximation=sap"]))
    assert station.plant.time_step() == 5e-4  # the file's former key plant_time_step
    assert station.plant.get_discrete_contact_approximation().name == "kSap"
    with pytest.raises(ConfigError, match=r"simulation.max_step: is simulation.simulator"
                                          r"\.max_step_size \(its former key\)"):
        scenario_from_dict({"simulation": {"max_step": 1e-3,
                                           "simulator": {"max_step_size": 2e-3}}})
    with pytest.raises(ConfigError, match="simulation.simulator.start_time: must be 0 s"):
        load_scenario("circle_force", ["simulation.simulator.start_time=1"])
    with pytest.raises(ConfigError, match="simulation.plant.contact_model: must be one of"):
        load_scenario("circle_force", ["simulation.plant.contact_model=hydroelastic"])


@pytest.mark.parametrize("edit, line", [
    (lambda t: t.replace("u_upper: [4.0, 4.0]\n", ""), "u_upper: missing key; required keys"),
    (lambda t: t + "u_upper: [4.0, 4.0]\n", "u_upper: duplicate key"),
    (lambda t: t.replace("x_lower: [", "x_lower: [true, "), "x_lower: must be a list of numbers"),
    (lambda t: t + "C: [[1.0]]\n", "C: unknown key; allowed: A, B, x_lower"),
])
def test_safety_problems_use_the_same_loader(tmp_path, edit, line):
    from mpfc_drake import DIAGRAMS_DIR
    from mpfc_drake.safety.config import SafetyConfigError, load_problem

    text = (DIAGRAMS_DIR / "safety" / "example_6_1.yaml").read_text()
    (tmp_path / "p.yaml").write_text(edit(text))
    with pytest.raises(SafetyConfigError) as e:
        load_problem(tmp_path / "p.yaml")
    assert str(e.value).startswith(line)


# -- one schema for both arms ------------------------------------------------------------------
def test_one_schema_for_both_arms_with_each_arms_defaults():
    """Both arms load into one Scenario; a file's ``arm`` picks its defaults (ARM_DEFAULTS),
    each call a fresh copy."""
    from mpfc_drake.config import ARM_DEFAULTS, Scenario, default_scenario

    planar, seven = load_scenario("circle_force"), load_scenario("lwr7_helix")
    assert type(planar) is type(seven) is Scenario
    assert (planar.arm, seven.arm) == ("planar", "lwr7")
    assert default_scenario() == Scenario() and ARM_DEFAULTS["planar"] == {}
    bare = scenario_from_dict({"arm": "lwr7", "name": "bare"})
    d = default_scenario("lwr7")
    assert (bare.path, bare.robot, bare.controller) == (d.path, d.robot, d.controller)
    assert bare.controller.solver == "rti" and bare.controller.q_bound == []
    assert len(bare.path.center) == 3 and len(bare.controller.weights_r) == 8
    d.controller.weights_posture[0] = 99.0
    assert default_scenario("lwr7").controller.weights_posture[0] == 10.0
    assert scenario_from_dict({"name": "bare"}).controller.solver == "snopt"


@pytest.mark.parametrize("name, override, message", [
    ("circle_force", "robot.posture=[0, 0]", "robot.posture: must be empty on the planar arm"),
    ("circle_force", "surface.kind=ball", "surface.kind: must be none on the planar arm"),
    ("circle_force", "path.kind=helix", "path.kind: must be one of circle"),
    ("circle_force", "arm=lwr7", "arm: must be planar in a planar scenario"),
    ("circle_force", "controller.limit_fraction=0.5",
     "controller.limit_fraction: must be 0.95 on the planar arm"),
    ("lwr7_helix", "robot.elbow=-1", "robot.elbow: must be 1 on the seven-joint arm"),
    ("lwr7_helix", "path.kind=circle", "path.kind: must be one of helix"),
    ("lwr7_helix", "path.points=[[0, 0], [1, 1], [2, 0]]", "path.points: must be empty on the"),
    ("lwr7_helix", "path.laps=2", "path.laps: must be 1 on the seven-joint arm"),
    ("lwr7_helix", "robot.friction_viscous=[0, 0]", "robot.friction_viscous: must be a list of 7"),
    ("lwr7_table_binormal", "robot.friction_coulomb=[0, 0, 0, -1, 0, 0, 0]",
     r"robot.friction_coulomb\[3\]: >= 0"),
    ("lwr7_table_binormal", "environment.kind=none", "environment.kind: must be spring or"),
    ("lwr7_table_binormal", "admittance.kind=adaptive", "admittance.kind: must be one of none"),
])
def test_a_value_the_arm_does_not_take_names_the_key(name, override, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.", 1)):
        load_scenario(name, [override])
