"""Non-nominal conditions and the ball experiment (Sec. 5.1.3, 5.2), with the RTI solver.

These are the long studies of the thesis (4-6 s simulated each): marked slow.
"""

import pytest

from mpfc_drake.config import load_scenario
from mpfc_drake.simulate import simulate

RTI = "controller.solver=rti"


def steady_force(name, duration, *overrides):
    scenario = load_scenario(name, [RTI, *overrides])
    result = simulate(scenario, duration=duration)
    assert result.summary["solver_failures"] == 0
    assert result.summary["max_abs_u_over_bound"] <= 1 + 1e-6
    return scenario, result.summary["mean_force_last_second_N"]


@pytest.mark.slow
@pytest.mark.parametrize("delay", [5, 7, 10])
def test_force_sensor_delay_fig_5_10(delay):
    scenario, f = steady_force("force_delay", 4.0, f"force_sensor.delay_steps={delay}")
    assert f == pytest.approx(scenario.admittance.desired_force, rel=0.05)


@pytest.mark.slow
def test_delay_compensation_converges():
    scenario, f = steady_force("force_delay", 4.0, "force_sensor.delay_steps=10",
                               "controller.delay_compensation=true")
    assert f == pytest.approx(scenario.admittance.desired_force, rel=0.05)


@pytest.mark.slow
def test_noise_zero_stiffness_fig_5_12():
    scenario, f = steady_force("noise_zero_stiffness", 4.0)
    assert scenario.force_sensor.noise_std == pytest.approx(0.2 * scenario.admittance.desired_force)
    assert f == pytest.approx(scenario.admittance.desired_force, rel=0.05)


@pytest.mark.slow
def test_varying_stiffness_fig_5_9():
    scenario, f = steady_force("varying_stiffness", 4.0)
    assert scenario.environment.stiffness_amplitude > 0
    assert f == pytest.approx(scenario.admittance.desired_force, rel=0.05)


@pytest.mark.slow
def test_ball_zero_stiffness_reaches_2N_nominal_misses():
    """Sec. 5.2: with the emulated ball (stiffer than assumed, inhomogeneous radius) the
    nominal admittance misses 2 N by more than 20 %, the zero-stiffness one reaches it."""
    _, f_zero = steady_force("ball_zero_stiffness", 6.0)
    _, f_nominal = steady_force("ball_nominal", 6.0)
    assert f_zero == pytest.approx(2.0, rel=0.10)
    assert abs(f_nominal - 2.0) > 0.2 * 2.0
