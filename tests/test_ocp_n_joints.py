"""The OCP and the NMPC block for n joints and an m-dimensional tool point:
the seven-joint model's Jacobians, the 2-joint generic model against the planar closed form,
the RTI on the helix against SNOPT, and the closed loops on the seven-joint station, each
built from a shipped scenario (lwr7_helix, lwr7_table_binormal, lwr7_sphere_force: the
settings of OcpSettings.from_scenario, the runs of mpfc_drake.simulate) with ``--set``-style
overrides where a test needs a variant."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from pydrake.solvers import SnoptSolver

from mpfc_drake.admittance import Admittance, ForceDirection
from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.config import load_any_scenario, load_scenario
from mpfc_drake.ocp.layout import OcpLayout
from mpfc_drake.ocp.model import P_DEPTH, P_FORCE, P_GAMMA_REF, P_TAU
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.paths import Circle
from mpfc_drake.robot import JointFriction
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.nlp import NlpSolver
from mpfc_drake.solvers.rti import RtiSolver
from mpfc_drake.task import force_direction
from mpfc_drake.task import make_lwr7_task as make_task

HELIX_SCENARIO = load_any_scenario("lwr7_helix")
HELIX_TASK = make_task(HELIX_SCENARIO)
ROBOT, HELIX = HELIX_TASK.robot, HELIX_TASK.path
#: lwr7_helix's OCP settings (task.py's Lwr7Task.joint_bounds: the URDF's limits times
#: limit_fraction, u's bound less max |g(q)| along the path, the YAML's weights and
#: redundancy rows)
HELIX_SETTINGS = OcpSettings.from_scenario(HELIX_SCENARIO, HELIX_TASK)
_ZEROS = "[0, 0, 0, 0, 0, 0, 0]"


def _helix_ocp(admittance=None, friction=None, **overrides):
    """lwr7_helix's OCP, with an ``admittance`` and a ``friction`` the scenario files do not
    have (d: the helix's normal), OcpSettings fields replaced by ``overrides``."""
    s = replace(HELIX_SETTINGS, **overrides)
    return PathFollowingOcp(ROBOT, ForceDirection(HELIX, "normal"), s, admittance, friction)


def _state_on_path(ocp, theta, theta_dot, rng):
    """x on the path at theta (q by inverse kinematics), moving along it at theta_dot."""
    q = ROBOT.inverse_kinematics(HELIX.position(theta), HELIX_TASK.posture)
    v = np.linalg.pinv(ROBOT.tool_jacobian(q)) @ HELIX.first(theta) * theta_dot
    x = np.concatenate([q, v, [theta, theta_dot]])
    if ocp.admittance is not None:
        x = np.concatenate([x, [0.002, -0.01]])
    return x


def _central_differences(f, z, eps=1e-6):
    cols = []
    for i in range(len(z)):
        dz = np.zeros(len(z))
        dz[i] = eps
        cols.append((f(z + dz) - f(z - dz)) / (2 * eps))
    return np.stack(cols, axis=-1)


def test_layout_is_the_thesis_one_for_two_joints_and_follows_n():
    planar = OcpLayout.make(2, 2, True, depth=True)
    assert (planar.nx, planar.nu, planar.n_param) == (8, 3, 5)
    assert (planar.theta, planar.gamma, planar.timing_input) == (4, 6, 2)
    assert (P_TAU, P_FORCE, P_GAMMA_REF, P_DEPTH) == (slice(0, 2), 2, 3, 4)
    seven = OcpLayout.make(7, 3, False)
    assert (seven.nx, seven.nu, seven.n_param, seven.theta, seven.force) == (16, 8, 9, 14, 7)
    assert seven.virtual == slice(14, 16) and seven.v == slice(7, 14)


ADMITTANCE = Admittance.nominal(1.0, 60.0, 300.0, 5.0, 1000.0)
# Friction scaled to each joint's inertia (M_77 = 7e-5 kg m^2: the planar arm's 0.3 N m s/rad
# on the wrist is a 2e-4 s time constant, beyond RK4's stability at 3 ms).
FRICTION7 = JointFriction(np.array([0.3, 0.3, 0.2, 0.2, 0.02, 0.01, 2e-4]),
                          np.array([0.2, 0.2, 0.1, 0.1, 0.01, 0.005, 1e-5]), 0.05)


@pytest.mark.parametrize("admittance, friction", [(None, None), (ADMITTANCE, FRICTION7)])
def test_seven_joint_model_and_cost_jacobians_are_central_differences(admittance, friction):
    """The 7-joint discretization (ArmDynamics' analytic route) and the node residuals with
    the redundancy rows: exact Jacobians in x, w and p; the horizon call equals the node-by-
    node one; the compiled residuals equal the numpy ones."""
    ocp = _helix_ocp(admittance, friction)
    L = ocp.layout
    rng = np.random.default_rng(3)
    x = _state_on_path(ocp, -5.0, 0.2, rng)
    x[L.arm] += rng.normal(0.0, 0.05, 2 * L.n)
    w = np.concatenate([rng.normal(0.0, 0.5, L.n), [1.5]])
    p = ocp.parameters(x[L.q], x[L.theta], np.array([1.0, -2.0, 3.0]))
    assert np.allclose(p[L.tau], ROBOT.tool_jacobian(x[L.q]).T @ [1.0, -2.0, 3.0])
    model = ocp.model
    x1, A, B = model.discrete_jacobians(x, w, p)
    assert B.shape == (L.nx, L.nu + L.n_param)
    assert np.array_equal(x1, model.discrete(x, w, p))
    A_fd = _central_differences(lambda z: model.discrete(z, w, p), x)
    B_fd = np.hstack([_central_differences(lambda z: model.discrete(x, z, p), w),
                      _central_differences(lambda z: model.discrete(x, w, z), p)])
    assert np.max(np.abs(A - A_fd)) < 1e-6 * max(1.0, np.max(np.abs(A)))
    assert np.max(np.abs(B - B_fd)) < 1e-6 * max(1.0, np.max(np.abs(B)))
    # the horizon call: every node equals discrete_jacobians (small torques: the wrist's
    # inertia is small, 0.5 N m held over the horizon spins it up)
    W = np.tile(np.concatenate([0.02 * w[L.u], [1.0]]), (ocp.N, 1))
    X = ocp.rollout(x, W, p)
    assert np.all(np.isfinite(X))
    Xn, An, Bn, r, Jr = ocp.linearize(X, W, p)
    for k in (0, ocp.N - 1):
        xk, Ak, Bk = model.discrete_jacobians(X[k], W[k], p)
        assert np.allclose(Xn[k], xk, rtol=0, atol=1e-13)
        assert np.allclose(An[k], Ak, rtol=0, atol=1e-11 * max(1.0, np.max(np.abs(Ak))))
        assert np.allclose(Bn[k], Bk, rtol=0, atol=1e-11 * max(1.0, np.max(np.abs(Bk))))
    # the node residuals: m path-error rows, theta, n joint-velocity rows, n posture rows
    assert r.shape == (ocp.N, L.m + 1 + 2 * L.n)
    r1, J1 = ocp.cost.state_residual(X[3], p)
    J_fd = _central_differences(lambda z: ocp.cost.state_residual(z, p, jacobian=False), X[3])
    assert np.max(np.abs(J1 - J_fd)) < 1e-6 * np.max(np.abs(J1))
    y, Jy = model.output(X[4][L.q])
    assert np.allclose(y, ROBOT.tool_position(X[4][L.q]), rtol=0, atol=1e-13)
    assert np.allclose(Jy, ROBOT.tool_jacobian(X[4][L.q]), rtol=0, atol=1e-12)
    r_np, Jr_np = ocp.cost._node_residuals_numpy(X[1:], *model.linearize(X, W, p)[3:], p)
    assert np.allclose(r, r_np, rtol=0, atol=1e-12 * np.max(np.abs(r_np)))
    assert np.allclose(Jr, Jr_np, rtol=0, atol=1e-12 * np.max(np.abs(Jr_np)))


class _PlaneOutput:
    """ArmDynamics of the planar URDF with its tool point in the path plane's coordinates
    (x, z from joint 2's axis, as robot.py's RobotModel): the generic n-joint route for the
    thesis's two joints."""

    def __init__(self, robot, friction):
        self.dynamics = ArmDynamics(robot.model, robot.tool_frame, friction)
        self.n, self.m, self.origin = 2, 2, robot.origin

    def acceleration(self, q, v, tau):
        return self.dynamics.acceleration(q, v, tau)

    def acceleration_derivatives(self, q, v, tau, method="analytic"):
        return self.dynamics.acceleration_derivatives(q, v, tau, method)

    def tool_position(self, q):
        y = self.dynamics.tool_position(q)
        return ca.vertcat(y[0] - self.origin[0], y[2] - self.origin[2])


@pytest.mark.parametrize("name", ["circle_pf", "circle_force"])
def test_two_joint_arm_dynamics_ocp_equals_the_planar_ocp(name):
    """The same problem through the two derivative routes of ocp/horizon.py: the planar
    closed form (AD) and the generic ArmDynamics (stage-wise sensitivities) linearize to the
    same numbers, and their RTI solves agree."""
    s = load_scenario(name, ["controller.solver=rti"])
    planar = PathFollowingOcp.from_scenario(s, JointFriction(np.array([0.3, 0.2]),
                                                             np.array([0.5, 0.4]), 0.05))
    generic = PathFollowingOcp(planar.robot, planar.direction, planar.s, planar.admittance,
                               planar.friction, arm=_PlaneOutput(planar.robot,
                                                                 planar.friction))
    assert planar.model.kernel.route == "ad" and generic.model.kernel.route == "analytic"
    rng = np.random.default_rng(5)
    theta = -5.5
    q = planar.robot.inverse_kinematics(planar.path.position(theta)) + rng.normal(0, 0.02, 2)
    x0 = np.concatenate([q, rng.normal(0, 0.2, 2), [theta, 0.15], [0.002, -0.01]][
        : 3 if planar.admittance is None else 4])
    p = planar.parameters(q, theta, np.array([0.5, -3.0]))
    W = np.tile([0.4, -0.3, 1.0], (planar.N, 1))
    X = planar.rollout(x0, W, p)
    for a, b in zip(planar.linearize(X, W, p), generic.linearize(X, W, p), strict=True):
        assert np.max(np.abs(a - b)) <= 1e-9 * max(1.0, np.max(np.abs(a)))
    sol_p = RtiSolver(planar).solve(x0, p, X, W, cold=True)
    sol_g = RtiSolver(generic).solve(x0, p, X, W, cold=True)
    assert sol_p.ok and sol_g.ok
    assert np.max(np.abs(sol_p.W - sol_g.W)) < 1e-6
    assert abs(sol_p.cost - sol_g.cost) <= 1e-9 * abs(sol_p.cost)


def test_seven_joint_rti_converges_on_the_helix_and_snopt_agrees():
    """From a sampled state on the helix, moving along it: RTI's Gauss-Newton iterates
    decrease the cost to a fixed point (its QP step vanishes: the KKT point of the OCP),
    inside every bound; SNOPT, from the same zero-input guess, finds the same optimum."""
    ocp = _helix_ocp()
    L = ocp.layout
    rng = np.random.default_rng(11)
    theta = float(rng.uniform(HELIX.theta_min + 0.5, HELIX.theta_max - 1.0))
    x0 = _state_on_path(ocp, theta, 0.2, rng)
    p = ocp.parameters(x0[L.q], theta, np.zeros(3))
    W0 = np.zeros((ocp.N, ocp.nu))
    X, W = ocp.rollout(x0, W0, p), W0
    rti = RtiSolver(ocp)
    costs, steps = [], []
    for _ in range(8):
        sol = rti.solve(x0, p, X, W)
        assert sol.ok
        steps.append(float(np.max(np.abs(sol.W - W))))
        X, W = sol.X, sol.W
        costs.append(ocp.cost(ocp.rollout(x0, W, p), W, p))
    assert all(b <= a * (1 + 1e-12) for a, b in zip(costs[1:], costs[2:], strict=False))
    assert steps[-1] < 1e-9 * max(1.0, np.max(np.abs(W)))
    assert ocp.constraints.feasible(X, W, 1e-9)
    assert np.max(np.abs(X[1:, L.q])) < np.min(ocp.s.q_bound)  # far inside, as on the path
    assert max(np.linalg.norm(ocp.cost.path_error(x)) for x in X) < 1e-5
    # SNOPT on the lifted transcription, converged tightly: the cost is flat in the torques
    # (R = 0.5 against 5e8 on the path error), at its default 1e-7 u_0 was 4e-3 N m off
    nlp = NlpSolver(ocp, "snopt", 2000)
    nlp.cold_options.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-11)
    snopt = nlp.solve(x0, p, ocp.rollout(x0, W0, p), W0, cold=True)
    assert snopt.ok, snopt.status
    c_snopt = ocp.cost(ocp.rollout(x0, snopt.W, p), snopt.W, p)
    assert abs(c_snopt - costs[-1]) <= 1e-9 * costs[-1]
    assert np.max(np.abs(snopt.W[0, L.u] - W[0, L.u])) < 1e-6  # N m
    assert np.max(np.abs(snopt.W - W)) < 1e-3


def test_redundancy_rows_are_off_by_default_and_bad_settings_are_refused():
    ocp = PathFollowingOcp.from_scenario(load_scenario("circle_force"))
    assert ocp.cost.n_res_state == 3 and ocp.cost.redundancy.n_posture == 0
    with pytest.raises(ValueError, match="weights_posture: needs 7"):
        _helix_ocp(weights_posture=(1.0,) * 6)
    with pytest.raises(ValueError, match="posture: needs 7"):
        _helix_ocp(posture=())
    with pytest.raises(ValueError, match="weights_w: needs 4"):
        _helix_ocp(weights_w=(5e8, 5e8, 10.0))
    with pytest.raises(ValueError, match="u_bound: needs 7"):
        _helix_ocp(u_bound=(6.0, 3.0))


def test_force_direction_along_any_axis_of_a_3d_frame():
    line = make_task(load_any_scenario("lwr7_table_binormal")).path
    theta = np.linspace(line.theta_min, line.theta_max, 5)
    b = ForceDirection(line, "binormal")
    assert np.allclose(b(theta), [0.0, 0.0, 1.0])  # the table normal
    assert np.allclose(b.derivative(theta), 0.0)
    n = ForceDirection(HELIX, "binormal")
    assert np.allclose(n.derivative(1.0), _central_differences(
        lambda z: n(z[0]), np.array([1.0]))[:, 0], atol=1e-8)
    assert np.allclose(ForceDirection(line, "axis", (0, 0, 2))(theta), [0.0, 0.0, 1.0])
    assert b.exerted_force(0.0, np.array([0.0, 0.0, -4.0])) == 4.0
    inward = ForceDirection(HELIX, "normal", sign=-1.0)  # the frame axis turned around
    outward = ForceDirection(HELIX, "normal")
    assert np.allclose(inward.derivative(theta), -outward.derivative(theta))
    p_in, dp_in, d_in, dd_in = inward.path_terms(theta)
    p_out, dp_out, d_out, dd_out = outward.path_terms(theta)
    assert np.array_equal(p_in, p_out) and np.array_equal(dp_in, dp_out)
    assert np.array_equal(d_in, -d_out) and np.array_equal(dd_in, -dd_out)
    with pytest.raises(ValueError, match="binormal needs a 3-D path"):
        ForceDirection(Circle((0.4, 0.55), 0.1), "binormal")
    with pytest.raises(ValueError, match="needs 3 components"):
        ForceDirection(line, "axis", (1.0, 0.0))


def _closed_loop(name: str, duration_s: float, *overrides: str):
    """`mpfc-drake simulate NAME --duration DURATION_S --set OVERRIDE ...`'s run in memory:
    (the scenario, mpfc_drake.simulate's SimulationResult)."""
    scenario = load_any_scenario(name, [f"simulation.duration={duration_s}", *overrides])
    return scenario, simulate(scenario)


@pytest.fixture(scope="module")
def helix_1s():
    """1 s of lwr7_helix as shipped (with the redundancy rows)."""
    return _closed_loop("lwr7_helix", 1.0)[1]


def test_free_space_helix_closed_loop_on_the_seven_joint_station(helix_1s):
    """1 s of the n-joint NMPC block (RTI, 3 ms) on Lwr7Station following lwr7_helix from
    rest on its start: the path error, no solver failure, every joint limit held, the
    plan's u and the joints' q' inside the OCP's bounds."""
    log, s = helix_1s.log, helix_1s.summary
    bounds = helix_1s.parts.controller.ocp.s
    t = log["t"]
    assert len(t) == 334  # rows k = 0..333 at t_k = k * 3 ms (mpfc_drake/log.py)
    np.testing.assert_allclose(t, 0.003 * np.arange(334), atol=1e-12)
    assert s["max_path_error_after_0.2s_m"] < 1e-5  # m
    assert s["fallbacks"] == 0 and s["solver_failures"] == 0
    assert np.all(log["solver_ok"] == 1.0)
    assert np.min(ROBOT.limits.position_margin(log["q"])) > 0.0
    assert np.all(np.abs(log["v"]) <= np.asarray(bounds.v_bound))
    assert np.all(np.abs(log["u"]) <= np.asarray(bounds.u_bound) + 1e-12)
    assert log["theta"][-1] > HELIX.theta_min + 0.3  # it moves along the path


def test_without_the_redundancy_rows_the_wrist_spins_up(helix_1s):
    """The redundancy rows hold the self-motion. Without them (both weight vectors zero:
    `--set controller.weights_posture=[0,...]` and weights_joint_velocity) only the torque
    cost acts on it and the Gauss-Newton Hessian's state part is singular along it: the
    wrist (joint 7: its rotation does not move the tool point) runs into the OCP's velocity
    bound within the second; with the shipped rows every joint stays far below its bound,
    close to the start. The path is followed either way."""
    scenario, run = _closed_loop("lwr7_helix", 1.0, f"controller.weights_posture={_ZEROS}",
                                 f"controller.weights_joint_velocity={_ZEROS}")
    assert run.parts.controller.ocp.cost.n_res_state == 4  # e (3), theta: no rows
    v_bound = np.asarray(run.parts.controller.ocp.s.v_bound)

    def worst(result):  # per joint: max |q'| / v_bound, max |q - q0| [rad]
        log = result.log
        return (np.max(np.abs(log["v"]) / v_bound, axis=0),
                np.max(np.abs(log["q"] - log["q"][0]), axis=0))

    free_v, free_dq = worst(run)
    held_v, held_dq = worst(helix_1s)
    assert np.argmax(free_v) == 6 and free_v[6] > 0.99 and free_dq[6] > 0.5
    assert np.max(held_v) < 0.2 and np.max(held_dq) < 0.3
    assert run.summary["max_path_error_after_0.2s_m"] < 1e-5
    assert run.summary["fallbacks"] == 0


@pytest.mark.parametrize("name, duration", [("lwr7_table_binormal", 1.0),
                                            ("lwr7_sphere_force", 1.5)])
def test_pressing_along_the_surface_normal_on_the_seven_joint_station(name, duration):
    """The table line (d = -binormal, into the table) and the ball's circle of latitude
    (d = -normal, into the ball), as shipped: the zero-stiffness admittance settles the force
    at F_d (b / k_e = 0.09 s on the 5e3 N/m spring), along the surface normal, on the
    updated path, without a solver failure."""
    scenario, run = _closed_loop(name, duration)
    log, task = run.log, run.parts.task
    t, force = log["t"], scenario.admittance.desired_force
    last = t > duration - 0.5
    d = force_direction(scenario, task.path)(log["theta"][last])
    f = log["f_contact"][last]
    f_exerted = -np.sum(d * f, axis=1)  # (4.23): the force the tool exerts along d
    assert np.max(np.abs(f_exerted - force)) < 0.02 * force  # N
    normal = np.broadcast_to(task.surface.outward_normal(log["y"][last]), f.shape)
    cos = np.sum(f * normal, axis=1) / np.linalg.norm(f, axis=1)
    assert np.degrees(np.arccos(np.min(cos))) < 3.0  # within 3 deg of the normal
    assert run.summary["max_path_error_after_0.2s_m"] < 1e-5
    assert run.summary["fallbacks"] == 0
    assert np.min(task.robot.limits.position_margin(log["q"])) > 0.0
