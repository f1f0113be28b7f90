"""The computed-torque impedance baseline (Sec. 3.2) on the thesis's circle."""

import numpy as np
import pytest

from mpfc_drake.config import load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate


@pytest.fixture(scope="module")
def circle_run():
    scenario = load_scenario("impedance_circle")
    return scenario, simulate(scenario, 3.0)


def test_impedance_circle_presses_the_desired_force(circle_run):
    scenario, result = circle_run
    log = result.log
    force = exerted_force(log, result.parts.direction)  # normal force on the wall (4.23)
    t = log["t"]
    last_quarter = t >= t[-1] - 0.25 * (t[-1] - t[0])
    F_d = scenario.admittance.desired_force
    assert np.mean(force[last_quarter]) == pytest.approx(F_d, rel=0.05)
    assert result.summary["mean_force_last_quarter_N"] == pytest.approx(
        np.mean(force[last_quarter]))


def test_impedance_circle_respects_torque_bounds(circle_run):
    scenario, result = circle_run
    u = result.log["u"]
    assert np.all(np.abs(u) <= np.asarray(scenario.controller.u_bound))
    assert result.summary["max_abs_u_over_bound"] <= 1.0


def test_impedance_circle_moves_along_the_path(circle_run):
    scenario, result = circle_run
    log = result.log
    # theta advances at path_speed and the tool stays near the (pressed-into) circle.
    assert np.allclose(np.diff(log["theta"][1:]), scenario.controller.path_speed
                       * scenario.controller.period)
    assert result.summary["mean_path_error_after_0.1s_m"] < 5e-3
