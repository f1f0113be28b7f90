"""The sampled sensors: the force sensor's delay and noise, the velocity estimator's
difference quotient and low-pass, their ports and their sampling times."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, Sine

from mpfc_drake.config import load_scenario
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.force_sensor import ForceSensor
from mpfc_drake.systems.velocity_estimator import VelocityEstimator

PERIOD = 0.003


def _closed_loop(overrides, duration=0.3):
    return simulate(load_scenario("impedance_circle", overrides), duration).log


@pytest.mark.parametrize("delay", [0, 3])
def test_force_sensor_delays_by_whole_samples(delay):
    log = _closed_loop([f"force_sensor.delay_steps={delay}"])
    f, m = log["f_contact"], log["f_measured"]
    assert np.any(np.abs(f) > 1.0)  # the tool presses: the comparison is not of zeros
    if delay == 0:
        assert np.array_equal(m, f)
    else:
        assert np.array_equal(m[delay:], f[:-delay])
        assert np.array_equal(m[:delay], np.repeat(f[:1], delay, axis=0))  # first sample held


def test_force_sensor_noise_statistics():
    std, delay, seed = 0.5, 2, 0
    log = _closed_loop([f"force_sensor.noise_std={std}", f"force_sensor.delay_steps={delay}",
                        f"force_sensor.seed={seed}"], duration=1.5)
    residual = log["f_measured"][delay:] - log["f_contact"][:-delay]
    n = residual.shape[0]
    for axis in range(2):
        r = residual[:, axis]
        assert np.std(r) == pytest.approx(std, rel=0.1)
        assert abs(np.mean(r)) < 4 * std / math.sqrt(n)
    # One Gaussian draw (both axes) per sample k, from a generator seeded with (seed, k).
    draws = np.array([np.random.default_rng([seed, k]).normal(0.0, std, 2) for k in range(n)])
    assert np.allclose(residual, draws, rtol=0, atol=1e-12)


def _sine_source_diagram(estimator, amplitudes, frequencies):
    """q(t) = a sin(w t), v(t) = a w cos(w t) into ``estimator``; its output logged."""
    builder = DiagramBuilder()
    sine = builder.AddSystem(Sine(amplitudes, frequencies, np.zeros(2)))
    mux = builder.AddSystem(Multiplexer([2, 2]))
    builder.Connect(sine.get_output_port(0), mux.get_input_port(0))
    builder.Connect(sine.get_output_port(1), mux.get_input_port(1))
    builder.AddSystem(estimator)
    builder.Connect(mux.get_output_port(0), estimator.get_input_port(0))
    logger = LogVectorOutput(estimator.get_output_port(0), builder, PERIOD)
    return builder.Build(), logger


def _run_estimator(estimator, steps, amplitudes, frequencies):
    diagram, logger = _sine_source_diagram(estimator, amplitudes, frequencies)
    simulator = Simulator(diagram)
    simulator.AdvanceTo((steps + 1) * PERIOD)
    data = logger.FindLog(simulator.get_context()).data().T
    # A logger publishes at t_k before the updates at t_k: row k+1 is what was latched at t_k.
    return data[1:steps + 1]


def test_velocity_estimator_is_filtered_difference_quotient():
    a, w, fc, steps = np.array([0.5, -0.3]), np.array([2 * math.pi, 3.0]), 100.0, 300
    out = _run_estimator(VelocityEstimator(PERIOD, fc, enabled=True), steps, a, w)
    t = PERIOD * np.arange(steps)
    q = a * np.sin(np.outer(t, w))
    alpha = math.exp(-2 * math.pi * fc * PERIOD)
    v = np.zeros_like(q)  # first sample: no difference quotient, the arm starts at rest
    for k in range(1, steps):
        v[k] = alpha * v[k - 1] + (1 - alpha) * (q[k] - q[k - 1]) / PERIOD
    assert np.allclose(out[:, :2], q, rtol=0, atol=1e-12)
    assert np.allclose(out[:, 2:], v, rtol=0, atol=1e-9)
    # After the start-up transient it tracks the true velocity (lag ~ 1/(2 pi fc) + delta/2).
    v_true = a * w * np.cos(np.outer(t, w))
    late = t > 0.1
    assert np.max(np.abs(out[late, 2:] - v_true[late])) < 0.05 * np.max(np.abs(a * w))


def test_velocity_estimator_disabled_passes_true_state():
    a, w, steps = np.array([0.5, -0.3]), np.array([2 * math.pi, 3.0]), 50
    out = _run_estimator(VelocityEstimator(PERIOD, 100.0, enabled=False), steps, a, w)
    t = PERIOD * np.arange(steps)
    assert np.allclose(out[:, :2], a * np.sin(np.outer(t, w)), rtol=0, atol=1e-12)
    assert np.allclose(out[:, 2:], a * w * np.cos(np.outer(t, w)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("system, inp, out", [
    (ForceSensor(PERIOD, 2, 0.1), ("force", 2), ("measured_force", 2)),
    (VelocityEstimator(PERIOD, 100.0), ("state", 4), ("estimated_state", 4)),
])
def test_sensor_ports_and_no_direct_feedthrough(system, inp, out):
    assert system.num_input_ports() == 1 and system.num_output_ports() == 1
    assert (system.get_input_port(0).get_name(), system.get_input_port(0).size()) == inp
    assert (system.get_output_port(0).get_name(), system.get_output_port(0).size()) == out
    assert not system.HasDirectFeedthrough(0, 0)
    assert not system.HasAnyDirectFeedthrough()


def test_force_sensor_samples_at_multiples_of_the_period():
    """The held value changes only at t_k = k * period: between samples the output holds."""
    builder = DiagramBuilder()
    sensor = builder.AddSystem(ForceSensor(PERIOD, 0))
    sine = builder.AddSystem(Sine(np.ones(2), np.array([7.0, 11.0]), np.zeros(2)))
    builder.Connect(sine.get_output_port(0), sensor.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_context()
    sensor_context = sensor.GetMyContextFromRoot(context)
    for k in range(6):
        for frac in (0.01, 0.5, 0.99):
            simulator.AdvanceTo((k + frac) * PERIOD)
            held = sensor.get_output_port(0).Eval(sensor_context)
            assert np.allclose(held, np.sin(np.array([7.0, 11.0]) * k * PERIOD), atol=1e-12)
            count = sensor_context.get_discrete_state(0).get_value()[-1]
            assert count == k + 1  # samples taken at t_0 .. t_k


def test_velocity_estimator_samples_at_multiples_of_the_period():
    builder = DiagramBuilder()
    est = builder.AddSystem(VelocityEstimator(PERIOD, 100.0, enabled=False))
    sine = builder.AddSystem(Sine(np.ones(4), np.full(4, 5.0), np.zeros(4)))
    builder.Connect(sine.get_output_port(0), est.get_input_port(0))
    simulator = Simulator(builder.Build())
    est_context = est.GetMyContextFromRoot(simulator.get_context())
    for k in range(5):
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        held = est.get_output_port(0).Eval(est_context)
        assert np.allclose(held, np.sin(5.0 * k * PERIOD), atol=1e-12)
