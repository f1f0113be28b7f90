"""SNOPT and IPOPT on the force scenarios (weights 5e10): the lifted path-error residuals
(solvers/nlp.py) let a warm-started solve converge in a few dozen iterations to the optimum of
the original transcription, and IPOPT's closed loop on circle_force has no solver failures."""

import numpy as np
import pytest
from _instances import check_solution, second_sample

from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.model import P_FORCE
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.nlp import NlpSolver


def _ocp(name):
    s = load_scenario(name)
    return PathFollowingOcp.from_scenario(s), s


@pytest.fixture(scope="module")
def force_instance():
    """circle_force in contact: 10 N along the normal measured, the tool on the path at
    theta = -2 pi + 0.05 moving at 0.2 1/s, the admittance at rest; the first (cold) plan
    from the reference, then the second sample warm-started at the shifted optimum."""
    ocp, s = _ocp("circle_force")
    theta0 = s.path.theta_min + 0.05
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(theta0))
    x0 = np.concatenate([q0, [0.0, 0.0, theta0, 0.2, 0.0, 0.0]])
    f_tool = -10.0 * ocp.direction(theta0)  # the wall pushes back along -d
    p = ocp.parameters(q0, theta0, f_tool)
    assert p[P_FORCE] == pytest.approx(10.0)
    x1, Xg, Wg, best = second_sample(ocp, x0, p)
    return ocp, s, p, x1, Xg, Wg, best


def test_warm_started_ipopt_on_circle_force_converges_to_the_tight_optimum(force_instance):
    """IPOPT on the original transcription: ~250 iterations (6.5 s) on closed-loop
    circle_force instances, or the iteration limit (42 of 100 samples); lifted ~25-60."""
    ocp, s, p, x1, Xg, Wg, best = force_instance
    ipopt = NlpSolver(ocp, "ipopt", s.controller.max_iterations)
    sol = ipopt.solve(x1, p, Xg, Wg)
    check_solution(ocp, sol, x1, best, 1e-6, p)
    assert ipopt.jacobian_evaluations // ocp.N <= 100  # ~ IPOPT iterations


def test_warm_started_snopt_on_circle_force_is_fast_and_accurate(force_instance):
    """The original transcription took SNOPT ~110 major iterations here (0.25 s), ~220 on
    closed-loop circle_force instances. Lifted, at the optimality tolerance 1e-7: ~13, the
    cost within 2e-5 of the tight optimum (the timing-law term dominates the cost). Where
    SNOPT stops inside that tolerance moves with rounding-level changes of the model: u_0
    was 4.6e-3 N m off here with Pinocchio's RK4, 1.6e-2 with the compiled closed form (the
    same F to 1e-13), and 2.9e-2 / 8.1e-3 at theta_min + 0.1, 2.5e-2 / 2.7e-2 at + 1.0
    (measured): u_0 to 3e-2 N m."""
    ocp, s, p, x1, Xg, Wg, best = force_instance
    snopt = NlpSolver(ocp, "snopt", s.controller.max_iterations)
    sol = snopt.solve(x1, p, Xg, Wg)
    check_solution(ocp, sol, x1, best, 5e-5, p, du0=3e-2)
    assert snopt.jacobian_evaluations // ocp.N <= 50  # ~ SNOPT major iterations


@pytest.mark.parametrize("kind", ["nmpc", "predictive_impedance"])
def test_lifted_and_original_transcriptions_share_the_cost(kind):
    """The lifted residuals r_k = sqrt(w) e(x_k) [and the force row of (3.31)] are exact at
    a consistent point: both programs evaluate the same cost there."""
    if kind == "nmpc":
        ocp, s = _ocp("circle_force")
    else:
        s = load_scenario("circle_force", ["controller.kind=predictive_impedance",
                                           "controller.force_weight=2000"])
        s.admittance.kind = "none"  # as make_predictive_impedance builds it
        ocp = PathFollowingOcp.from_scenario(s)
        assert ocp.cost.force_residual
    theta0 = s.path.theta_min + 0.3
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(theta0)) + 1e-3
    virtual = [theta0, 0.1, 1e-3, 0.0] if ocp.admittance is not None else [theta0, 0.1]
    x0 = np.concatenate([q0, [0.01, -0.02], virtual])
    p = ocp.parameters(q0, theta0, np.array([1.0, -2.0]))
    W = np.tile([0.5, -0.3, 1.0], (ocp.N, 1))
    X = ocp.rollout(x0, W, p)
    costs = []
    for lifted in (False, True):
        nlp = NlpSolver(ocp, "snopt", 10, lifted=lifted)
        nlp.update_parameters(p)
        z = np.zeros(nlp.prog.num_vars())
        nlp.prog.SetDecisionVariableValueInVector(nlp.X, X, z)
        nlp.prog.SetDecisionVariableValueInVector(nlp.W, W, z)
        if lifted:
            R = np.array([ocp.cost.state_residual(x, p, jacobian=False)[nlp._lifted_rows]
                          for x in X[1:]])
            nlp.prog.SetDecisionVariableValueInVector(nlp.R, R, z)
        costs.append(float(np.sum(nlp.prog.EvalBindings(nlp.prog.GetAllCosts(), z))))
    r0 = ocp.cost.state_residual(X[0], p, False)
    reference = ocp.cost(X, W, p) - ocp.s.period_s * float(r0 @ r0)  # nodes 1..N only
    assert costs[0] == pytest.approx(reference, rel=1e-12)
    assert costs[1] == pytest.approx(reference, rel=1e-12)


@pytest.mark.slow
def test_ipopt_closed_loop_circle_force_0_3_s():
    """0.3 s of circle_force with IPOPT: no solver failures (42 of 100 before the lifting),
    the force and the path error of the real-time iteration."""
    rti = simulate(load_scenario("circle_force", ["controller.solver=rti"]), duration=0.3)
    s = load_scenario("circle_force", ["controller.solver=ipopt"])
    run = simulate(s, duration=0.3)
    summary, log = run.summary, run.log
    assert summary["solver"] == "ipopt"
    assert summary["solver_failures"] == 0
    assert summary["mean_force_last_quarter_N"] == pytest.approx(
        rti.summary["mean_force_last_quarter_N"], abs=0.01)
    assert summary["mean_path_error_after_0.1s_m"] <= 2.0 * rti.summary[
        "mean_path_error_after_0.1s_m"]
    c = s.controller
    assert np.all(np.abs(log["u"]) <= np.asarray(c.u_bound) + 1e-9)
    assert np.all(np.abs(log["q"]) <= np.asarray(c.q_bound))
    assert np.all(np.abs(log["v"]) <= np.asarray(c.v_bound))
