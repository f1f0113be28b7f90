"""The whole task, slow: every force scenario traverses its whole path, the path
end is held, off-path starts on both sides, laps. Run with ``python -m pytest -q -m slow``."""

import numpy as np
import pytest

from mpfc_drake.config import load_scenario
from mpfc_drake.metrics import exerted_force, path_error
from mpfc_drake.simulate import simulate

pytestmark = pytest.mark.slow


def _run(name, *overrides, duration=None):
    scenario = load_scenario(name, list(overrides))
    return scenario, simulate(scenario, duration=duration)


def _check_traversal(scenario, run):
    """The whole path, 0 failures and fallbacks, theta' and u inside their bounds."""
    s, log, c = run.summary, run.log, scenario.controller
    assert s["path_progress"] > 0.99, s["theta_end"]
    assert s["solver_failures"] == 0
    assert log["fallback_count"][-1] == 0
    lo, hi = c.theta_dot_bounds
    assert np.all(log["theta_dot"] >= lo - 1e-9) and np.all(log["theta_dot"] <= hi + 1e-9)
    assert np.all(np.abs(log["u"]) <= np.asarray(c.u_bound) + 1e-9)


@pytest.mark.parametrize("solver", ["rti", "snopt"])
def test_circle_force_goes_around_with_10_N(solver):
    """Figs. 5.4/5.5: once around the circle pressing 10 N (Table C.4's torque bounds)."""
    scenario, run = _run("circle_force", f"controller.solver={solver}")
    _check_traversal(scenario, run)
    assert run.summary["theta_end"] >= -0.05
    t, force = run.log["t"], exerted_force(run.log, run.parts.direction)
    assert np.all(np.abs(force[t >= 0.5] - 10.0) <= 0.1)


@pytest.mark.parametrize("stiffness", [5e3, 1e4, 5e4, 1e5, 5e5])
def test_stiffness_sweep_goes_around(stiffness):
    """Fig. 5.6: the sweep's walls (admittance mass by Table C.2's rule)."""
    mass = 2.0 if stiffness <= 1e4 else 1.0
    scenario, run = _run("circle_force", f"environment.stiffness={stiffness:g}",
                         f"admittance.mass={mass:g}")
    _check_traversal(scenario, run)
    assert abs(run.summary["mean_force_last_second_N"] - 10.0) < 0.1


@pytest.mark.parametrize("name", ["sine_force", "varying_stiffness", "force_delay",
                                  "noise_nominal", "noise_zero_stiffness",
                                  "noise_high_stiffness", "ball_nominal", "ball_zero_stiffness",
                                  "ball_zero_force"])
def test_force_scenario_traverses_its_path(name):
    """(circle_force_tight is not here: Table C.2's torque bounds cannot hold 10 N on the
    whole circle, by design; measured, the tool stops at theta = -4.0.)"""
    scenario, run = _run(name)
    _check_traversal(scenario, run)


def test_circle_pf_rests_at_the_path_end():
    """20 s: theta reaches theta_max and stays, 0 QP failures."""
    scenario, run = _run("circle_pf", "controller.solver=rti", duration=20.0)
    _check_traversal(scenario, run)
    end = run.log["t"] > 18.0
    assert np.all(np.abs(run.log["theta"][end]) <= 1e-9)  # theta_max = 0 (QP tolerance)
    assert np.max(np.abs(run.log["v"][end])) < 1e-4


@pytest.mark.parametrize("dq2", [+0.02, -0.02])
def test_off_path_start_waits_then_follows_the_whole_path(dq2):
    """Fig. 5.27: theta' stays near 0 while the tool is far from the path, then the whole
    circle is followed."""
    base = load_scenario("circle_pf")
    from mpfc_drake.paths import make_path
    from mpfc_drake.robot import RobotModel
    from mpfc_drake.station import initial_configuration

    q0, _ = initial_configuration(base, RobotModel(0.0), make_path(base.path))
    scenario, run = _run("circle_pf", "controller.solver=rti",
                         f"robot.initial_q=[{q0[0] + dq2},{q0[1]}]")
    _check_traversal(scenario, run)
    err = path_error(run.log, run.parts.direction)
    far = err > 5e-3
    assert far[0] and np.all(run.log["theta_dot"][far] < 0.05)


def test_two_laps():
    scenario, run = _run("circle_pf", "controller.solver=rti", "path.laps=2")
    _check_traversal(scenario, run)
    assert run.summary["theta_start"] == pytest.approx(-4 * np.pi)
