"""The thesis's other controllers (issue 15): impedance (3.16) and its static trade-off
(3.27, Fig. 3.4, (3.30)), feedback linearization (Sec. 4.1)."""

import numpy as np
import pytest

from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.impedance import ellipse_residual, optimal_locus, static_impedance


@pytest.mark.parametrize("k_d", [500.0, 2000.0, 8000.0])
def test_impedance_without_integral_term_is_the_static_tradeoff(k_d):
    """(3.16) with impedance_force_gain 0 against the flat 5e3 N/m wall: the steady force and
    depth of (3.27), F_d k_e / (K_d + k_e) and F_d / (K_d + k_e), within 1 %."""
    scenario = load_scenario("impedance_tradeoff", [f"controller.impedance_stiffness={k_d}",
                                                    "simulation.duration=0.8"])
    result = simulate(scenario)
    log, direction = result.log, result.parts.direction
    last = log["t"] >= log["t"][-1] - 0.3
    force = exerted_force(log, direction)
    depth = np.sum(direction(log["theta"]) * (log["y"] - direction.path.position(log["theta"])),
                   axis=1)
    F_d, k_e = scenario.admittance.desired_force, scenario.environment.stiffness
    offset, f_e = static_impedance(F_d, k_e, k_d)
    assert np.mean(force[last]) == pytest.approx(f_e, rel=0.01)
    assert np.mean(depth[last]) == pytest.approx(offset, rel=0.01)
    assert f_e == pytest.approx(F_d * k_e / (k_d + k_e))  # short of F_d: the trade-off
    assert np.all(log["gamma"] == 0.0)  # no integral term


def test_optimal_loci_lie_on_the_ellipse():
    """Fig. 3.4: with k_d = k_mod^2 / k_e (3.29) the optimal (y, f_e) lie on (3.30)."""
    f_d, y_d = 60000.0, 2.0  # the thesis's Fig. 3.4
    k_env = np.logspace(-3, 12, 500)
    for k_mod in (1e4, 3e4, 1e5):
        y, f_e = optimal_locus(f_d, y_d, k_mod, k_env)
        assert np.max(np.abs(ellipse_residual(y, f_e, f_d, y_d, k_mod))) < 1e-9
        # soft environments: position control (y -> y_d); stiff ones: force control (f -> f_d)
        assert y[0] == pytest.approx(y_d, rel=1e-6) and f_e[-1] == pytest.approx(f_d, rel=1e-6)
    # a point off the optimum (k_d = 2 k_mod^2 / k_e) is off the ellipse
    y, f_e = static_impedance(f_d, 8000.0, 2 * 3e4**2 / 8000.0, y_d)
    assert abs(ellipse_residual(y, f_e, f_d, y_d, 3e4)) > 1e-3


def test_feedback_linearization_presses_the_force_along_the_circle():
    scenario = load_scenario("circle_force", ["controller.kind=feedback_linearization",
                                              "controller.path_speed=0.4"])
    result = simulate(scenario, 1.0)
    s = result.summary
    assert s["mean_force_last_quarter_N"] == pytest.approx(10.0, rel=0.01)
    assert s["mean_path_error_after_0.1s_m"] < 1e-4
    assert s["max_abs_u_over_bound"] <= 1.0
    assert result.log["theta"][-1] > result.log["theta"][0] + 0.3


def test_feedback_linearization_refuses_a_tangential_force():
    with pytest.raises(ConfigError, match="admittance.direction"):
        load_scenario("circle_force", ["controller.kind=feedback_linearization",
                                       "admittance.direction=tangential"])
