"""Random scenarios the Drake way: ``randomization:`` with Drake's schema distributions,
realized by SetRandomContext (the joint offset) and by the sample's build (the other keys),
for RandomSimulation and MonteCarloSimulation."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import RandomSimulation

from mpfc_drake.config import ConfigError, load_any_scenario, load_scenario, scenario_from_dict
from mpfc_drake.config.loader import dump_scenario, load_yaml
from mpfc_drake.diagram import make_diagram
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.monte_carlo import RandomScenario, campaign_scenario, monte_carlo
from mpfc_drake.randomization import realize
from mpfc_drake.runner import make_simulator
from mpfc_drake.task import make_lwr7_task as make_task
from mpfc_drake.testing import build_rig

OFFSET = "randomization.robot.initial_q_offset=!Gaussian {mean: 0.0, stddev: 0.01}"
STIFFNESS = "randomization.environment.stiffness=!Uniform {min: 3000, max: 8000}"
# the controller's model fixed: a drawn wall stiffness compiles nothing
SHORT = ["controller.solver=rti", "simulation.duration=0.06", "admittance.assumed_stiffness=5000"]


def _q0(log):
    return log["q"][0]


def test_yaml_tags_load_and_dump():
    data = load_yaml("""
random_seed: 11
randomization:
  environment.stiffness: !Uniform {min: 3000, max: 8000}
  environment.surface_offset: !Gaussian {mean: 0.0, stddev: 0.001}
  robot.initial_q_offset: !UniformVector {min: [-0.01, -0.01], max: [0.01, 0.01]}
  force_sensor.delay_steps: !UniformDiscrete {values: [0, 2, 4]}
""", "test")
    s = scenario_from_dict(data)
    assert s.random_seed == 11
    assert s.randomization["environment.stiffness"].max == 8000.0
    text = dump_scenario(s)
    assert "!Uniform" in text and "!UniformVector" in text and "!Gaussian" in text


@pytest.mark.parametrize("override, message", [
    ("randomization.environment.stiffnes=!Uniform {min: 1, max: 2}", "unknown scenario key"),
    ("randomization.path.kind=!Uniform {min: 0, max: 1}", "is not a number"),
    ("randomization.controller.u_bound=!Uniform {min: 0, max: 1}", "vector distribution"),
    ("randomization.force_sensor.delay_steps=!Uniform {min: 0, max: 3}", "whole number"),
    ("randomization.environment.stiffness=!Uniform {min: 2, max: 1}", "min <= max"),
    ("randomization.robot.initial_q_offset=!UniformVector {min: [0], max: [1]}",
     "must draw 2 entries"),
    ("randomization.environment.stiffness=[1, 2]", "Drake schema distributions"),
    ("randomization.environment.stiffness=!Foo {min: 1}", r"got .*!Foo \{min: 1\}"),
])
def test_bad_randomization_is_refused_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=message) as e:
        load_scenario("circle_force", [override])
    assert str(e.value).startswith("randomization")


def test_a_tag_outside_randomization_is_refused_as_written():
    with pytest.raises(ConfigError, match=r"^path.radius: must be a number, got !Uniform "
                                          r"\{min: 1, max: 2\}$"):
        load_scenario("circle_force", ["path.radius=!Uniform {min: 1, max: 2}"])


def test_a_draw_outside_the_allowed_range_is_refused():
    s = load_scenario("circle_force", ["randomization.environment.stiffness="
                                       "!Uniform {min: -20, max: -10}"])
    with pytest.raises(ConfigError, match="randomization: a draw is refused: environment"):
        realize(s, RandomGenerator(0))


def test_realize_draws_sorted_keys_reproducibly_and_leaves_the_joint_offset():
    s = load_scenario("circle_force", [STIFFNESS, OFFSET, "randomization.force_sensor."
                                       "noise_std=!Uniform {min: 0.1, max: 0.5}"])
    a, b, c = (realize(s, RandomGenerator(seed)) for seed in (1, 1, 2))
    assert a.environment.stiffness == b.environment.stiffness != c.environment.stiffness
    assert 3000 <= a.environment.stiffness <= 8000 and 0.1 <= a.force_sensor.noise_std <= 0.5
    assert a.force_sensor.seed == b.force_sensor.seed != c.force_sensor.seed
    assert list(a.randomization) == ["robot.initial_q_offset"]
    assert s.environment.stiffness == 5000.0  # the scenario itself is not changed


def test_default_context_is_deterministic_and_random_context_draws_the_offset():
    scenario = load_scenario("circle_force", SHORT + [OFFSET])
    rig = build_rig(scenario)
    default = rig.run_to(0.03)
    np.testing.assert_array_equal(_q0(default.log), rig.parts.q0)
    again = rig.fresh().run_to(0.03)
    np.testing.assert_array_equal(default.log["q"], again.log["q"])
    drawn = [rig.fresh().set_random_context(RandomGenerator(seed)).run_to(0.03)
             for seed in (5, 5, 6)]
    np.testing.assert_array_equal(_q0(drawn[0].log), _q0(drawn[1].log))
    # The same draw on the same diagram: equal to rounding (the blocks' warm starts, such
    # as the nearest point's Newton start, live in the Python objects, not the context).
    np.testing.assert_allclose(drawn[0].log["q"], drawn[1].log["q"], rtol=0, atol=1e-12)
    assert np.all(np.abs(_q0(drawn[0].log) - rig.parts.q0) > 1e-6)
    assert np.all(np.abs(_q0(drawn[0].log) - _q0(drawn[2].log)) > 1e-6)


def test_random_simulation_on_a_public_api_diagram():
    """Drake's RandomSimulation on make_diagram's diagram: SetRandomContext after
    make_simulator draws the offset (it no longer overwrites a start set by hand)."""
    scenario = load_scenario("circle_force", SHORT + [OFFSET])
    parts = make_diagram(scenario)
    plant = parts.plant

    def first_q(system, context):
        return float(plant.GetPositions(plant.GetMyContextFromRoot(context))[0])

    out = [RandomSimulation(lambda g: make_simulator(parts, scenario), first_q, 0.0,
                            RandomGenerator(seed)) for seed in (3, 3, 4)]
    assert out[0] == out[1] != out[2]
    assert abs(out[0] - parts.q0[0]) > 1e-6


def test_monte_carlo_samples_are_distinct_and_reproducible_from_the_snapshot():
    scenario = load_scenario("circle_force", SHORT + [OFFSET, STIFFNESS])
    results = monte_carlo(scenario, "mean_force_last_second_N", 3)
    values = [r.output for r in results]
    assert len(set(values)) == 3
    study = RandomScenario(scenario)
    again = RandomSimulation(study, study.output("mean_force_last_second_N"),
                             study.final_time, results[1].generator_snapshot)
    assert again == values[1]
    assert monte_carlo(scenario, "mean_force_last_second_N", 1)[0].output == values[0]


def test_seven_joint_offset_is_drawn_by_the_plant():
    scenario = load_any_scenario("lwr7_sphere_force", [
        "randomization.robot.initial_q_offset=!UniformVector {min: [-0.01, -0.01, -0.01, "
        "-0.01, -0.01, -0.01, -0.01], max: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01]}",
        "randomization.environment.stiffness=!Uniform {min: 3000, max: 8000}"])
    sample = realize(scenario, RandomGenerator(2))
    assert 3000 <= sample.environment.stiffness <= 8000
    assert list(sample.randomization) == ["robot.initial_q_offset"]
    task = make_task(sample)
    station = Lwr7Station(task.surface, sample.environment, q0=task.q0,
                          initial_q_offset=sample.randomization["robot.initial_q_offset"])
    plant = station.plant
    context = station.CreateDefaultContext()
    np.testing.assert_array_equal(plant.GetPositions(plant.GetMyContextFromRoot(context)),
                                  task.q0)
    drawn = []
    for seed in (4, 4, 5):
        station.SetRandomContext(context, RandomGenerator(seed))
        drawn.append(plant.GetPositions(plant.GetMyContextFromRoot(context)).copy())
    np.testing.assert_array_equal(drawn[0], drawn[1])
    assert np.all((np.abs(drawn[0] - task.q0) > 0) & (np.abs(drawn[0] - task.q0) <= 0.01))
    assert np.all(drawn[0] != drawn[2])


def test_campaign_row_equals_its_monte_carlo_sample():
    """A campaign run (its own draws) and the MonteCarloSimulation sample of the same draws
    as Deterministic randomization give the same force over the last second."""
    from mpfc_drake.campaign import _simulate, draw_runs

    duration = 3.0
    run = next(r for r in draw_runs(30, seed=3, duration_s=duration)
               if r.arm == "planar" and r.case == "none" and r.noise_std_N > 0.2)
    row = _simulate(run, duration)["force_last_second_N"]
    [sample] = monte_carlo(campaign_scenario(run, duration), "mean_force_last_second_N", 1)
    assert sample.output == pytest.approx(row, rel=1e-12, abs=1e-12)


def test_the_monte_carlo_command(tmp_path, capsys):
    from mpfc_drake.cli import main

    out = tmp_path / "mc.csv"
    args = ["monte-carlo", "circle_force_random", "--samples", "2", "--duration", "0.06",
            "--out", str(out)]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert main(args[:-2] + ["--seed", "7"]) == 0  # the file's random_seed
    assert capsys.readouterr().out == first
    lines = first.strip().splitlines()
    assert lines[0].startswith("sample,environment.stiffness,environment.surface_offset,")
    assert len(lines) == 3 and lines[1] != lines[2]
    assert out.read_text().count("\n") == 3
    assert main(["monte-carlo", "circle_force", "--samples", "2"]) == 2
    assert "error: randomization: the scenario draws nothing" in capsys.readouterr().err
    assert main(["monte-carlo", "circle_force_random", "--samples", "0"]) == 2
    assert "error: --samples: must be in [1, 10000], got 0" in capsys.readouterr().err


def test_a_dumped_randomized_scenario_loads_back_and_is_listed(tmp_path, capsys):
    from mpfc_drake.cli import main

    s = load_scenario("circle_force_random")
    text = dump_scenario(s)
    again = scenario_from_dict(load_yaml(text, "scenario.yaml"))
    assert dump_scenario(again) == text
    assert main(["list"]) == 0
    assert "circle_force_random" in capsys.readouterr().out


STATION_DRAWS = [OFFSET, STIFFNESS,
                 "randomization.environment.surface_offset=!Gaussian {mean: 0.0, stddev: 5e-4}",
                 "randomization.force_sensor.noise_std=!Uniform {min: 0.05, max: 0.5}"]


def _drawn(study, system, context):
    s = study.sample_scenario(system, context)
    return (s.environment.stiffness, s.environment.surface_offset, s.force_sensor.noise_std,
            s.force_sensor.seed)


def test_one_built_diagram_serves_every_sample_its_context_draws():
    from pydrake.systems.analysis import MonteCarloSimulation

    scenario = load_scenario("circle_force", SHORT + STATION_DRAWS)
    study = RandomScenario(scenario)
    drawn = []

    def output(system, context):
        drawn.append(_drawn(study, system, context))
        return study.output("mean_force_last_second_N")(system, context)

    results = MonteCarloSimulation(make_simulator=study, output=output,
                                   final_time=study.final_time, num_samples=3,
                                   generator=RandomGenerator(11))
    assert study.builds == 1  # one diagram: SetRandomContext drew every key
    assert len(set(drawn)) == 3 and len({d[3] for d in drawn}) == 3  # the noise seeds too
    for k, offset, noise, _ in drawn:
        assert 3000 <= k <= 8000 and abs(offset) < 5e-3 and 0.05 <= noise <= 0.5
    assert len({r.output for r in results}) == 3
    again = RandomSimulation(study, output, study.final_time, results[1].generator_snapshot)
    assert drawn[-1] == drawn[1]
    assert again == pytest.approx(results[1].output, rel=0, abs=1e-9)


def test_a_sample_drawn_in_its_context_is_the_scenario_built_with_its_values():
    from mpfc_drake.simulate import simulate

    scenario = load_scenario("circle_force", SHORT + STATION_DRAWS[1:])
    study = RandomScenario(scenario)
    log = {}

    def output(system, context):
        log.update(study.log(system, context), drawn=study.sample_scenario(system, context))
        return 0.0

    RandomSimulation(study, output, study.final_time, RandomGenerator(4))
    built = simulate(log["drawn"]).log  # the drawn values as the scenario's own
    assert log["drawn"].environment.stiffness != scenario.environment.stiffness
    np.testing.assert_allclose(log["q"], built["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(log["f_measured"], built["f_measured"], rtol=0, atol=1e-9)


def test_the_default_context_of_the_drawing_station_is_the_nominal_run():
    from mpfc_drake.simulate import simulate

    scenario = load_scenario("circle_force", SHORT + STATION_DRAWS[1:])
    parts = make_diagram(scenario)
    draws = parts.station.scenario_draws
    context = parts.diagram.CreateDefaultContext()
    values = draws.GetOutputPort("values").Eval(draws.GetMyContextFromRoot(context))
    assert values.tolist() == [5000.0, 0.0, 0.0, 0.0]  # stiffness, offset, noise, seed
    nominal = load_scenario("circle_force", SHORT)
    np.testing.assert_array_equal(simulate(scenario, parts=parts).log["q"],
                                  simulate(nominal).log["q"])


def test_keys_the_controller_fixes_at_its_build_are_drawn_at_each_build():
    mass = "randomization.admittance.mass=!Uniform {min: 0.8, max: 1.5}"
    scenario = load_scenario("circle_force", SHORT + [mass, STIFFNESS])
    study = RandomScenario(scenario)
    results = [RandomSimulation(study, study.output("mean_force_last_second_N"),
                                study.final_time, RandomGenerator(seed)) for seed in (1, 2)]
    assert study.builds == 3  # the scenario's own diagram, then one a sample
    assert results[0] != results[1]
    drawn = study.sample_scenario(study._last[0])
    assert 0.8 <= drawn.admittance.mass <= 1.5 and drawn.admittance.mass != 1.0


@pytest.mark.parametrize("key", ["environment.stiffness", "admittance.assumed_stiffness"])
def test_the_nmpc_follows_an_assumed_stiffness_drawn_in_the_context(key):
    """k^_e drawn in the context (the wall's when the scenario assumes it, or its own): the
    NMPC's admittance follows it when the run is initialized, and the sample is the
    scenario built with the drawn value."""
    from mpfc_drake.simulate import simulate

    base = ["controller.solver=rti", "simulation.duration=0.06"]
    draw = f"randomization.{key}=!Uniform {{min: 3000, max: 8000}}"
    scenario = load_scenario("circle_force", base + [draw])
    study = RandomScenario(scenario)
    seen = {}

    def output(system, context):
        seen.update(study.log(system, context), drawn=study.sample_scenario(system, context),
                    k_hat=study._last[1].controller._k_hat)
        return 0.0

    RandomSimulation(study, output, study.final_time, RandomGenerator(8))
    assert study.builds == 1
    drawn = seen["drawn"]
    k = drawn.assumed_stiffness
    assert 3000 <= k <= 8000 and seen["k_hat"] == k
    built = simulate(drawn).log
    np.testing.assert_allclose(seen["q"], built["q"], rtol=0, atol=1e-12)
    # the default context again: the nominal k^_e and run
    nominal = simulate(load_scenario("circle_force", base)).log
    parts = study._last[1]
    again = simulate(scenario, parts=parts).log
    assert parts.controller._k_hat == 5000.0
    np.testing.assert_allclose(again["q"], nominal["q"], rtol=0, atol=1e-12)


def test_a_key_whose_draws_could_be_refused_is_drawn_at_the_build():
    scenario = load_scenario("circle_force", SHORT + [
        "randomization.environment.stiffness=!Gaussian {mean: 5000, stddev: 2000}"])
    assert make_diagram(scenario).station.scenario_draws is None  # k < 0 within 10 sigma


def test_seven_joint_station_draws_the_sensor_noise_in_its_context():
    from pydrake.systems.analysis import MonteCarloSimulation

    scenario = load_any_scenario("lwr7_table_binormal", [
        "simulation.duration=0.03",
        "randomization.force_sensor.noise_std=!Uniform {min: 0.5, max: 2.0}"])
    study = RandomScenario(scenario)
    noise = []

    def output(system, context):
        noise.append(study.sample_scenario(system, context).force_sensor.noise_std)
        return float(study.log(system, context)["f_measured"][-1, 2])

    results = MonteCarloSimulation(make_simulator=study, output=output,
                                   final_time=study.final_time, num_samples=2,
                                   generator=RandomGenerator(2))
    assert study.builds == 1 and len(set(noise)) == 2
    assert all(0.5 <= n <= 2.0 for n in noise)
    assert results[0].output != results[1].output
