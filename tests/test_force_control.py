"""Path following with force feedback (problem 4.41): closed-loop runs with the RTI solver."""

import numpy as np
import pytest
from _formulas import nominal_steady_force

from mpfc_drake.config import load_scenario
from mpfc_drake.simulate import simulate

RTI = "controller.solver=rti"


def run(name, duration, *overrides):
    scenario = load_scenario(name, [RTI, *overrides])
    return scenario, simulate(scenario, duration=duration)


def assert_bounds_hold(scenario, summary):
    eps = 1e-6
    assert summary["max_abs_u_over_bound"] <= 1 + eps
    assert summary["max_abs_q_over_bound"] <= 1 + eps
    assert summary["max_abs_v_over_bound"] <= 1 + eps
    lo, hi = scenario.controller.theta_dot_bounds
    assert lo - eps <= summary["theta_dot_min"] and summary["theta_dot_max"] <= hi + eps
    assert summary["solver_failures"] == 0


def test_circle_force_zero_stiffness_reaches_desired_force():
    scenario, result = run("circle_force", 1.0)
    s = result.summary
    assert s["mean_force_last_quarter_N"] == pytest.approx(10.0, rel=0.02)
    assert s["theta_end"] > s["theta_start"] + 0.2  # it moves along the path meanwhile
    assert s["mean_path_error_after_0.1s_m"] < 1e-5  # to the updated path (4.41e)
    assert np.max(result.log["gamma"]) > 0  # the path was pushed into the wall
    assert_bounds_hold(scenario, s)


@pytest.mark.parametrize("overrides, desired", [
    (("admittance.desired_force=6.0",), 6.0),
    (("environment.stiffness=2e4", "admittance.mass=1.0"), 10.0),
    (("admittance.damping=300.0",), 10.0),
])
def test_circle_force_overrides(overrides, desired):
    scenario, result = run("circle_force", 1.0, *overrides)
    assert result.summary["mean_force_last_quarter_N"] == pytest.approx(desired, rel=0.02)
    assert_bounds_hold(scenario, result.summary)


@pytest.mark.parametrize("assumed", [5000.0, 10000.0])
def test_nominal_admittance_lands_on_its_steady_state(assumed):
    """f = F_d k_e (k^ + k_d) / (k^ (k_d + k_e)) (4.29): exact when k^ = k_e, short when
    k^ overestimates k_e."""
    k_e, k_d = 5000.0, 300.0
    scenario, result = run("circle_force", 1.5, "admittance.kind=nominal",
                           f"admittance.stiffness={k_d}", "admittance.damping=440.0",
                           f"admittance.assumed_stiffness={assumed}")
    expected = nominal_steady_force(10.0, k_e, assumed, k_d)
    assert result.summary["mean_force_last_quarter_N"] == pytest.approx(expected, rel=0.03)
    assert_bounds_hold(scenario, result.summary)
    if assumed > k_e:
        assert expected < 0.98 * 10.0  # the test can tell the two cases apart


def test_sine_force_along_fixed_axis():
    scenario, result = run("sine_force", 1.5)
    assert scenario.admittance.direction == "axis"
    assert result.summary["mean_force_last_quarter_N"] == pytest.approx(5.0, rel=0.02)
    assert_bounds_hold(scenario, result.summary)


def test_circle_force_tight_holds_torque_bounds():
    scenario, result = run("circle_force_tight", 1.0)
    assert scenario.controller.u_bound == [6.0, 3.0]
    assert_bounds_hold(scenario, result.summary)


def test_tangential_direction_shifts_along_the_tangent():
    """With direction tangential the updated path moves along t (4.5): in free space with a
    desired force the offset grows along the path, as m gamma'' + b gamma' = F_d says."""
    scenario, result = run("circle_pf", 0.3, "admittance.kind=zero_stiffness",
                           "admittance.direction=tangential", "admittance.desired_force=1.0",
                           "admittance.damping=500.0", "controller.weights_w=[5e10,5e10,10]",
                           "admittance.gamma_bounds=[-0.01,0.01]")
    log = result.log
    assert log["gamma"][-1] > 0
    d = result.parts.direction
    shift = log["y"][-1] - d.path.position(log["theta"][-1])
    t_hat = d.path.tangent(log["theta"][-1])
    assert abs(shift @ t_hat - log["gamma"][-1]) < 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("k_e, mass", [(5e3, 2.0), (1e4, 2.0), (5e4, 1.0), (1e5, 1.0),
                                       (5e5, 1.0)])
def test_stiffness_sweep_fig_5_6(k_e, mass):
    scenario, result = run("circle_force", 3.0, f"environment.stiffness={k_e}",
                           f"admittance.mass={mass}")
    assert result.summary["mean_force_last_quarter_N"] == pytest.approx(10.0, rel=0.02)
    assert_bounds_hold(scenario, result.summary)
