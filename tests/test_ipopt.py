"""IPOPT on the NMPC's OCP: warm-started solves converge, and short closed loops meet
Table 5.1 with no solver failures and every bound held."""

import numpy as np
import pytest
from _instances import check_solution, second_sample

from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.nlp import NlpSolver


def _ocp(name):
    s = load_scenario(name)
    return PathFollowingOcp.from_scenario(s), s


def test_warm_started_ipopt_solve_converges_to_snopts_optimum():
    """The second sample of circle_pf: IPOPT from the shifted optimal plan must report success
    (the default 6-pair L-BFGS memory hit the iteration limit here) at SNOPT's optimum."""
    ocp, s = _ocp("circle_pf")
    theta0 = s.path.theta_min
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(theta0))
    x0 = np.concatenate([q0, [0.0, 0.0, theta0, 0.0]])
    p = ocp.parameters(q0, theta0, np.zeros(2))
    x1, Xg, Wg, best = second_sample(ocp, x0, p)

    ipopt = NlpSolver(ocp, "ipopt", s.controller.max_iterations)
    sol = ipopt.solve(x1, p, Xg, Wg)
    check_solution(ocp, sol, x1, best, 1e-7, p)

def _ipopt_closed_loop(name, bound, duration, overrides=()):
    s = load_scenario(name, ["controller.solver=ipopt", *overrides])
    r = simulate(s, duration=duration)
    summary, log = r.summary, r.log
    c = s.controller
    assert summary["solver"] == "ipopt"
    assert summary["solver_failures"] == 0
    assert summary["mean_path_error_after_0.1s_m"] <= bound
    lo, hi = c.theta_dot_bounds
    assert np.all(log["theta_dot"] >= lo - 1e-9) and np.all(log["theta_dot"] <= hi + 1e-9)
    assert np.all(np.abs(log["u"]) <= np.asarray(c.u_bound) + 1e-9)
    assert np.all(np.abs(log["q"]) <= np.asarray(c.q_bound))
    assert np.all(np.abs(log["v"]) <= np.asarray(c.v_bound))
    assert summary["theta_end"] > summary["theta_start"]
    return summary


def test_ipopt_closed_loop_circle_pf_table_5_1():
    _ipopt_closed_loop("circle_pf", 3.444e-6, 0.15)


def test_ipopt_closed_loop_sine_pf_table_5_1():
    _ipopt_closed_loop("sine_pf", 1.284e-6, 0.15)


@pytest.mark.slow
@pytest.mark.parametrize("name, bound, overrides", [
    ("circle_pf", 3.444e-6, ()),
    ("sine_pf", 1.284e-6, ()),
    ("circle_pf", 3.444e-6, ("path.center=[0.42,0.5]", "path.radius=0.08")),
    ("sine_pf", 1.284e-6, ("path.amplitude=0.02",)),
])
def test_ipopt_closed_loop_0_3_s(name, bound, overrides):
    _ipopt_closed_loop(name, bound, 0.3, overrides)
