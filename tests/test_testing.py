"""mpfc_drake.testing: the helpers for users' own pytest files, on both arms."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import MonteCarloSimulation

from mpfc_drake.config import load_scenario
from mpfc_drake.monte_carlo import RandomScenario
from mpfc_drake.testing import (
    assert_force_band,
    assert_path_error_below,
    assert_within_bounds,
    build_rig,
)


@pytest.fixture(scope="module")
def circle():
    return build_rig("circle_force", ["controller.solver=rti"])


def test_a_run_passes_the_checks_it_meets_and_fails_the_others_clearly(circle):
    run = circle.fresh().run_to(0.9)
    assert run.t[-1] == pytest.approx(0.9)  # one row a period, 0 .. 0.9 s
    assert_force_band(run, 9.0, 11.0, after_s=0.6)
    assert_path_error_below(run, 1e-4, after_s=0.1)
    assert_within_bounds(run, margin=1.0)
    with pytest.raises(AssertionError, match=r"force left \[10.5, 11\] N after 0.6 s: "
                                             r"[0-9.]+ N at t = [0-9.]+ s \(\d+ of \d+ rows"):
        assert_force_band(run, 10.5, 11.0, after_s=0.6)
    with pytest.raises(AssertionError, match=r"path error above 1e-09 m after 0.1 s"):
        assert_path_error_below(run, 1e-9)
    with pytest.raises(AssertionError, match=r"joint torque reached [0-9.]+ x its bound "
                                             r"\(allowed 0.5\)"):
        assert_within_bounds(run, margin=0.5)
    with pytest.raises(AssertionError, match="no row after 5 s"):
        assert_force_band(run, 0.0, 20.0, after_s=5.0)


def test_fresh_contexts_repeat_the_run_and_the_rig_refuses_late_randomization(circle):
    a, b = circle.fresh(), circle.fresh()
    ra, rb = a.run_to(0.09), b.run_to(0.09)
    np.testing.assert_array_equal(ra.log["q"], rb.log["q"])
    np.testing.assert_array_equal(ra.force, rb.force)
    with pytest.raises(RuntimeError, match="the run has started"):
        a.set_random_context(RandomGenerator(0))
    with pytest.raises(ValueError, match="at least one period"):
        b.fresh().run_to(0.0)


def test_seven_joint_rig():
    rig = build_rig("lwr7_sphere_force", ["simulation.duration=0.1"])
    run = rig.run_to(0.06)
    assert set(run.limit_ratio) == {"position", "velocity", "torque"}
    assert run.force.shape == run.t.shape == run.path_error.shape
    assert_within_bounds(run)


def test_a_users_monte_carlo_test():
    """The docs' example (docs/analysis.md): MonteCarloSimulation of a randomized scenario,
    each sample's log checked with the helpers."""
    study = RandomScenario(load_scenario(
        "circle_force", ["controller.solver=rti", "simulation.duration=0.3",
                         "admittance.assumed_stiffness=5000",
                         "randomization.environment.stiffness=!Uniform {min: 4e3, max: 6e3}"]))
    forces = []

    def checked_force(log):
        assert np.all(np.isfinite(log["q"]))
        forces.append(float(log["f_contact"][-1] @ log["f_contact"][-1]) ** 0.5)
        return forces[-1]

    results = MonteCarloSimulation(study, study.output(checked_force), study.final_time, 2,
                                   RandomGenerator(7))
    assert [r.output for r in results] == forces and forces[0] != forces[1]
