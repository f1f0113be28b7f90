"""The real-time iteration solves the same OCP: its closed loop meets Table 5.1 within 2x."""

import numpy as np
import pytest

from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.nlp import NlpSolver
from mpfc_drake.ocp.rti import RtiSolver
from mpfc_drake.simulate import simulate

TABLE_5_1 = {"circle_pf": 3.444e-6, "sine_pf": 1.284e-6}


@pytest.mark.parametrize("name", ["circle_pf", "sine_pf"])
def test_rti_path_error_within_twice_table_5_1(name):
    scenario = load_scenario(name, ["controller.solver=rti"])
    s = simulate(scenario, duration=0.6).summary
    assert s["mean_path_error_after_0.1s_m"] <= 2 * TABLE_5_1[name]
    assert s["solver_failures"] == 0
    assert s["theta_end"] > s["theta_start"]
    assert s["max_abs_u_over_bound"] <= 1 + 1e-9


def test_rti_converges_to_the_snopt_optimum_on_one_instance():
    """Iterated to convergence from the same cold start, RTI's Gauss-Newton steps reach the
    optimum SNOPT finds for the same OCP object."""
    scenario = load_scenario("circle_force", ["controller.solver=rti"])
    from mpfc_drake.diagram import make_diagram

    parts = make_diagram(scenario)
    ocp = parts.controller.ocp
    x0 = np.concatenate([parts.q0, [0.0, 0.0], [parts.theta0, 0.0, 0.0, 0.0]])
    ocp.set_parameters(x0[:2], x0[4], np.array([0.0, 0.0]))
    W = np.zeros((ocp.N, ocp.nu))
    X = ocp.rollout(x0, W)
    rti = RtiSolver(ocp).solve(x0, X, W, cold=True)
    snopt = NlpSolver(ocp, "snopt", 200).solve(x0, X, W, cold=True)
    assert rti.ok and snopt.ok
    c_rti = ocp.cost(ocp.rollout(x0, rti.W), rti.W)
    c_snopt = ocp.cost(ocp.rollout(x0, snopt.W), snopt.W)
    assert c_rti <= c_snopt * (1 + 1e-6)
    assert np.max(np.abs(rti.W[0, :2] - snopt.W[0, :2])) < 1e-3
