"""The seven-joint station's force sensor and velocity estimator: the
scenario keys, the ports' sizes and a short closed loop through them."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from mpfc_drake.admittance import contact_torque_filter_gain
from mpfc_drake.assembly import make_controller
from mpfc_drake.cli import main
from mpfc_drake.config import ConfigError, load_any_scenario
from mpfc_drake.config.schema import ForceSensorConfig, VelocityEstimatorConfig
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.force_sensor import ForceSensor
from mpfc_drake.systems.velocity_estimator import VelocityEstimator
from mpfc_drake.task import make_lwr7_task as make_task


# -- the scenario keys -----------------------------------------------------------------------
def test_sensor_sections_are_scenario_keys():
    s = load_any_scenario("lwr7_table_binormal")
    assert s.force_sensor == ForceSensorConfig()
    assert s.velocity_estimator == VelocityEstimatorConfig()
    s = load_any_scenario("lwr7_table_binormal", [
        "force_sensor.delay_steps=2", "force_sensor.noise_std=0.2", "force_sensor.seed=7",
        "velocity_estimator.enabled=true", "velocity_estimator.cutoff_frequency=150"])
    assert (s.force_sensor.delay_steps, s.force_sensor.noise_std, s.force_sensor.seed) == (
        2, 0.2, 7)
    assert s.velocity_estimator.enabled and s.velocity_estimator.cutoff_frequency == 150.0


@pytest.mark.parametrize("override, message", [
    ("force_sensor.delay_steps=-1", "force_sensor.delay_steps: must be a whole number"),
    ("force_sensor.delay_steps=1.5", "force_sensor.delay_steps"),
    ("force_sensor.noise_std=-0.1", "force_sensor.noise_std"),
    ("force_sensor.noise_std=50", "force_sensor.noise_std: must be <= max(admittance"),
    ("force_sensor.delay=2", "force_sensor.delay: unknown key"),
    ("velocity_estimator.cutoff_frequency=0", "velocity_estimator.cutoff_frequency"),
    ("velocity_estimator.enabled=maybe", "velocity_estimator.enabled"),
])
def test_bad_sensor_values_name_the_key(override, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        load_any_scenario("lwr7_table_binormal", [override])


def test_delay_longer_than_the_run_is_refused():
    with pytest.raises(ConfigError, match=r"force_sensor\.delay_steps: the delay must be"):
        load_any_scenario("lwr7_helix", ["simulation.duration=0.03",
                                         "force_sensor.delay_steps=10"])


def test_cli_bad_sensor_value_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "lwr7_table_binormal", "--set", "force_sensor.delay_steps=-2",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "force_sensor.delay_steps" in err[0]
    assert not out.exists()


# -- the ports -------------------------------------------------------------------------------
def test_station_ports_are_sized_by_the_arm():
    station = Lwr7Station()
    assert station.GetOutputPort("measured_force").size() == 3
    assert station.GetOutputPort("estimated_state").size() == 14
    assert station.force_sensor.get_input_port(0).size() == 3
    assert station.velocity_estimator.get_input_port(0).size() == 14
    # the planar sizes stay the defaults
    assert ForceSensor(0.003).GetOutputPort("measured_force").size() == 2
    assert VelocityEstimator(0.003).GetOutputPort("estimated_state").size() == 4


def _sampled(system, inputs, period=0.003):
    """The system's only output after each sample t_k = k period of inputs[k] (a Simulator
    of the lone block, its input held over each period)."""
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    out = []
    for k, u in enumerate(inputs):
        system.get_input_port(0).FixValue(context, u)
        simulator.AdvanceTo((k + 0.5) * period)
        out.append(system.get_output_port(0).Eval(context).copy())
    return np.array(out)


def test_three_axis_sensor_delays_and_holds_each_axis():
    samples = [np.array([1.0, -2.0, 3.0]) * (k + 1) for k in range(4)]
    out = _sampled(ForceSensor(0.003, delay_steps=2, size=3), samples)
    # first the start repeated, then f(t_{k-2})
    np.testing.assert_array_equal(out, [samples[0], samples[0], samples[0], samples[1]])


def test_seven_joint_estimator_is_the_filtered_difference_quotient():
    period, cutoff = 0.003, 100.0
    q0, q1 = np.linspace(0.1, 0.7, 7), np.linspace(0.1, 0.7, 7) + 0.003 * np.arange(7)
    x = _sampled(VelocityEstimator(period, cutoff, True, n_joints=7),
                 [np.concatenate((q, np.ones(7))) for q in (q0, q1)], period)
    a = np.exp(-2 * np.pi * cutoff * period)
    np.testing.assert_array_equal(x[:, :7], [q0, q1])
    np.testing.assert_array_equal(x[0, 7:], np.zeros(7))  # the first sample: at rest
    np.testing.assert_allclose(x[1, 7:], (1 - a) * (q1 - q0) / period, rtol=1e-12)


# -- the NMPC block's delay settings ----------------------------------------------------------
def _discrete_state_size(system) -> int:
    xd = system.CreateDefaultContext().get_discrete_state()
    return sum(xd.get_vector(i).size() for i in range(xd.num_groups()))


def test_nmpc_block_reads_the_force_delay():
    """force_sensor.delay_steps reaches the seven-joint NMPC as it does the planar one: the
    held contact torque's low-pass gain (5.2a) of controller.contact_torque_lowpass, the
    contact record's depths over the delay (d + 1) and, with controller.delay_compensation,
    the buffer of the last d tool positions (force_shift: m = 3 a sample)."""
    def block(*overrides):
        s = load_any_scenario("lwr7_table_binormal", list(overrides))
        task = make_task(s)
        return s, make_controller(s, task, task.theta0, q0=task.q0)

    s0, plain = block()
    s2, delayed = block("force_sensor.delay_steps=2")
    _, compensated = block("force_sensor.delay_steps=2", "controller.delay_compensation=true")
    _, unfiltered = block("force_sensor.delay_steps=2", "controller.contact_torque_lowpass=0")
    assert plain._tau_gain == unfiltered._tau_gain == 1.0
    c = s2.controller
    gain = contact_torque_filter_gain(2, c.period, c.contact_torque_lowpass)
    assert 0.0 < gain < 1.0 and delayed._tau_gain == gain
    # the anti-windup's depths (2) and the sensor-fault record's (q, q', u) of 2 more samples
    assert _discrete_state_size(delayed) == _discrete_state_size(plain) + 2 + 2 * 3 * 7
    assert _discrete_state_size(compensated) == _discrete_state_size(delayed) + 2 * 3


def test_bad_delay_compensation_method_names_the_key():
    with pytest.raises(ConfigError, match="controller.delay_compensation_method"):
        load_any_scenario("lwr7_table_binormal", ["controller.delay_compensation_method=x"])


# -- a short closed loop through the sensors -------------------------------------------------
def test_short_closed_loop_with_delay_and_noise():
    """0.3 s on the table: the NMPC reads the sensor's delayed, noisy force with no solver
    failure and inside the joint limits; the log's f_measured is f_contact two samples back
    plus the noise."""
    s = load_any_scenario("lwr7_table_binormal", [
        "force_sensor.delay_steps=2", "force_sensor.noise_std=0.2"])
    r = simulate(s, duration=0.3)
    log, summary = r.log, r.summary
    assert summary["solver_failures"] == 0 and summary["fallbacks"] == 0
    assert summary["joint_limits_held"] is True
    assert log["f_measured"].shape == log["f_contact"].shape == (101, 3)
    noise = log["f_measured"][2:] - log["f_contact"][:-2]
    assert 0.15 < noise.std() < 0.25  # noise_std 0.2 N per axis, 297 draws
    assert abs(noise.mean()) < 0.05
    np.testing.assert_array_equal(log["v_est"], log["v"])  # the estimator disabled


def test_closed_loop_estimate_is_the_filtered_difference_quotient_of_q():
    s = load_any_scenario("lwr7_table_binormal", ["velocity_estimator.enabled=true"])
    log = simulate(s, duration=0.06).log
    period = s.controller.period
    a = np.exp(-2 * np.pi * s.velocity_estimator.cutoff_frequency * period)
    assert log["v_est"].shape == log["v"].shape == (21, 7)
    np.testing.assert_array_equal(log["v_est"][0], np.zeros(7))
    expected = a * log["v_est"][:-1] + (1 - a) * np.diff(log["q"], axis=0) / period
    np.testing.assert_allclose(log["v_est"][1:], expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(log["f_measured"], log["f_contact"])  # delay 0, no noise


def test_defaults_feed_the_true_force_and_state():
    r = simulate(load_any_scenario("lwr7_table_binormal"), duration=0.06)
    np.testing.assert_array_equal(r.log["f_measured"], r.log["f_contact"])
    np.testing.assert_array_equal(r.log["v_est"], r.log["v"])
