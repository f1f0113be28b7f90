"""Scenario loading: overrides, and bad input that stops before anything is simulated."""

import pytest

from mpfc_drake.cli import main
from mpfc_drake.config import ConfigError, load_scenario, scenario_names


def test_every_shipped_scenario_loads():
    for name in scenario_names():
        assert load_scenario(name).name == name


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
