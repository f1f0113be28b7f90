"""IPOPT on the NMPC's OCP (issue 3): warm-started solves converge, and short closed loops meet
Table 5.1 with no solver failures and every bound held."""

import numpy as np
import pytest
from pydrake.solvers import SnoptSolver, SolverOptions

from mpfc_drake.admittance import ForceDirection, make_admittance
from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.nlp import NlpSolver
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.paths import make_path
from mpfc_drake.robot import RobotModel
from mpfc_drake.simulate import simulate


def _ocp(name):
    s = load_scenario(name)
    path = make_path(s.path)
    robot = RobotModel(s.robot.tool_length, with_gravity=False)
    direction = ForceDirection(path, s.admittance.direction, s.admittance.axis)
    return PathFollowingOcp(robot, direction, OcpSettings.from_scenario(s),
                            make_admittance(s)), s


def _tight_snopt(ocp):
    ref = NlpSolver(ocp, "snopt", 2000)
    opts = SolverOptions()
    sid = SnoptSolver.id()
    opts.SetOption(sid, "Major optimality tolerance", 1e-9)
    opts.SetOption(sid, "Major feasibility tolerance", 1e-10)
    opts.SetOption(sid, "Major iterations limit", 2000)
    ref.options = ref.cold_options = opts
    return ref


def test_warm_started_ipopt_solve_converges_to_snopts_optimum():
    """The second sample of circle_pf: IPOPT from the shifted optimal plan must report success
    (the default 6-pair L-BFGS memory hit the iteration limit here) at SNOPT's optimum."""
    ocp, s = _ocp("circle_pf")
    theta0 = s.path.theta_min
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(theta0))
    x0 = np.concatenate([q0, [0.0, 0.0, theta0, 0.0]])
    ocp.set_parameters(q0, theta0, np.zeros(2))
    ref = _tight_snopt(ocp)
    W0 = np.zeros((ocp.N, ocp.nu))
    first = ref.solve(x0, ocp.rollout(x0, W0), W0, cold=True)
    assert first.ok, first.status
    x1 = first.X[1]
    Xg, Wg = ocp.shift(first.X, first.W)
    best = ref.solve(x1, Xg, Wg)  # not .ok: SNOPT may stop just short of 1e-9

    ipopt = NlpSolver(ocp, "ipopt", s.controller.max_iterations)
    sol = ipopt.solve(x1, Xg, Wg)
    assert sol.ok, sol.status
    assert np.allclose(sol.X[0], x1)
    assert abs(sol.cost - best.cost) <= 1e-7 * max(1.0, abs(best.cost))
    defects = [np.max(np.abs(ocp.discrete(sol.X[k], sol.W[k], False) - sol.X[k + 1]))
               for k in range(ocp.N)]
    assert max(defects) < 1e-8
    tol = 1e-9
    assert np.all(sol.X[1:] >= ocp.x_lower - tol) and np.all(sol.X[1:] <= ocp.x_upper + tol)
    assert np.all(sol.W >= ocp.w_lower - tol) and np.all(sol.W <= ocp.w_upper + tol)
    assert np.max(np.abs(sol.W[0, :2] - best.W[0, :2])) < 1e-2  # N m, the applied input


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
