"""The OCP (mpfc_drake.ocp): exact Jacobians, prediction against Drake's plant, one NLP solve,
and short closed-loop runs against Table 5.1."""

import numpy as np
import pytest
from _oracle import pinocchio_discrete, pinocchio_state_residual
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.model import P_FORCE, P_TAU
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.robot import JointFriction, RobotModel, add_robot
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.fri import FriGravityCompensation


def _ocp(name="circle_pf", overrides=(), friction=None, substeps=None):
    s = load_scenario(name, list(overrides))
    if substeps is not None:
        s.controller.integrator_substeps = substeps
    return PathFollowingOcp.from_scenario(s, friction), s


def _state(ocp, theta=-5.5, rng=None):
    rng = rng or np.random.default_rng(0)
    q = ocp.robot.inverse_kinematics(ocp.path.position(theta)) + rng.normal(0, 0.02, 2)
    x = np.concatenate([q, rng.normal(0, 0.2, 2), [theta, 0.15]])
    if ocp.nx == 8:
        x = np.concatenate([x, [0.002, -0.01]])
    return x


FRICTION = JointFriction(np.array([0.3, 0.2]), np.array([0.5, 0.4]), 0.05)
CASES = [
    ("circle_pf", (), None),
    ("circle_force", (), None),
    ("circle_force", ("admittance.kind=nominal", "admittance.stiffness=300"), FRICTION),
    ("sine_force", (), FRICTION),
]


@pytest.mark.parametrize("name, overrides, friction", CASES)
@pytest.mark.parametrize("substeps", [1, 2])
def test_discrete_jacobians_vs_central_differences_and_pinocchio(name, overrides, friction,
                                                                 substeps):
    """The one discretization (compiled closed form, CasADi derivatives) is Pinocchio's RK4
    (the oracle) to rounding, and its Jacobians in x, w and p are the central differences."""
    ocp, _ = _ocp(name, overrides, friction, substeps)
    rng = np.random.default_rng(1)
    x = _state(ocp, rng=rng)
    w = np.array([1.5, -0.8, 2.0])
    p = ocp.parameters(x[:2], x[4], np.zeros(2))
    p[P_TAU], p[P_FORCE] = [0.7, -0.4], 6.0
    model = ocp.model
    x1, A, B = model.discrete_jacobians(x, w, p)
    assert np.allclose(x1, model.discrete(x, w, p), rtol=0, atol=1e-15)
    assert B.shape == (ocp.nx, ocp.nu + ocp.n_param)
    x1_o, A_o, B_o = pinocchio_discrete(ocp, x, w, p, jacobians=True)
    assert np.allclose(x1, x1_o, rtol=0, atol=1e-13)
    assert np.allclose(A, A_o, rtol=0, atol=1e-11 * max(1.0, np.max(np.abs(A))))
    assert np.allclose(B, B_o, rtol=0, atol=1e-11 * max(1.0, np.max(np.abs(B))))
    eps = 1e-6
    A_fd = np.empty_like(A)
    for i in range(ocp.nx):
        dx = np.zeros(ocp.nx)
        dx[i] = eps
        A_fd[:, i] = (model.discrete(x + dx, w, p) - model.discrete(x - dx, w, p)) / (2 * eps)
    B_fd = np.empty_like(B)
    for j in range(ocp.nu):
        dw = np.zeros(ocp.nu)
        dw[j] = eps
        B_fd[:, j] = (model.discrete(x, w + dw, p) - model.discrete(x, w - dw, p)) / (2 * eps)
    for j in range(ocp.n_param):
        dp = np.zeros(ocp.n_param)
        dp[j] = eps
        B_fd[:, ocp.nu + j] = (model.discrete(x, w, p + dp)
                               - model.discrete(x, w, p - dp)) / (2 * eps)
    scale = max(1.0, np.max(np.abs(A)))
    assert np.max(np.abs(A - A_fd)) < 1e-7 * scale
    assert np.max(np.abs(B - B_fd)) < 1e-7 * max(1.0, np.max(np.abs(B)))
    if ocp.admittance is None:
        assert np.all(B[:, ocp.nu + P_FORCE] == 0.0)  # f only enters the admittance
    else:
        assert abs(B[7, ocp.nu + P_FORCE]) > 0.0


@pytest.mark.parametrize("name, overrides", [("circle_pf", ()), ("circle_force", ()),
                                             ("sine_force", ())])
def test_state_residual_jacobian_vs_central_differences(name, overrides):
    ocp, _ = _ocp(name, overrides)
    x = _state(ocp, theta=-2.3)
    p = ocp.parameters(x[:2], x[4], np.array([1.0, -2.0]))
    cost = ocp.cost
    r, Jr = cost.state_residual(x, p)
    assert np.allclose(r, cost.state_residual(x, p, jacobian=False))
    r_o, Jr_o = pinocchio_state_residual(ocp, x, p)  # Pinocchio's kinematics
    assert np.allclose(r, r_o, rtol=1e-12, atol=1e-9)
    assert np.allclose(Jr, Jr_o, rtol=1e-12, atol=1e-9)
    eps = 1e-7
    J_fd = np.empty_like(Jr)
    for i in range(ocp.nx):
        dx = np.zeros(ocp.nx)
        dx[i] = eps
        J_fd[:, i] = (cost.state_residual(x + dx, p, False)
                      - cost.state_residual(x - dx, p, False)) / (2 * eps)
    assert np.max(np.abs(Jr - J_fd)) < 1e-6 * max(1.0, np.max(np.abs(Jr)))


def _drake_one_period(q, v, u, period, tool_length=0.0):
    """Drake's continuous plant driven by the FRI block (u + g(q(t))) with u held constant."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    add_robot(plant, tool_length)
    plant.Finalize()
    fri = builder.AddSystem(FriGravityCompensation(RobotModel(tool_length, with_gravity=True)))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(u, dtype=float)))
    builder.Connect(source.get_output_port(), fri.GetInputPort("u"))
    builder.Connect(plant.get_state_output_port(), fri.GetInputPort("state"))
    builder.Connect(fri.GetOutputPort("tau"), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q)
    plant.SetVelocities(plant_context, v)
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 1e-4)
    simulator.get_mutable_integrator().set_target_accuracy(1e-12)
    simulator.Initialize()
    simulator.AdvanceTo(period)
    return plant.GetPositions(plant_context), plant.GetVelocities(plant_context)


@pytest.mark.parametrize("u", [[0.0, 0.0], [5.0, -2.5], [-6.0, 3.0]])
def test_prediction_matches_drake_plant(u):
    ocp, s = _ocp("circle_pf")
    x = _state(ocp, theta=-4.0, rng=np.random.default_rng(3))
    x[2:4] = [0.3, -0.4]
    w = np.array([u[0], u[1], 0.0])
    x1 = ocp.step(x, w, np.zeros(ocp.n_param))
    q1, v1 = _drake_one_period(x[:2], x[2:4], u, s.controller.period)
    err = np.max(np.abs(np.concatenate([q1, v1]) - x1[:4]))
    assert err < 1e-6, err


def _first_solve(name="circle_pf"):
    from mpfc_drake.solvers.nlp import NlpSolver

    ocp, s = _ocp(name)
    theta0 = s.path.theta_min
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(theta0))
    x0 = np.concatenate([q0, [0.0, 0.0, theta0, 0.0], np.zeros(ocp.nx - 6)])
    p = ocp.parameters(q0, theta0, np.zeros(2))
    W0 = np.zeros((ocp.N, ocp.nu))
    solver = NlpSolver(ocp, "snopt", s.controller.max_iterations)
    return ocp, x0, p, solver.solve(x0, p, ocp.rollout(x0, W0, p), W0, cold=True)


def test_one_snopt_solve_respects_bounds():
    ocp, x0, p, sol = _first_solve()
    assert sol.ok, sol.status
    X, W = sol.X, sol.W
    assert np.allclose(X[0], x0)
    tol = 1e-7
    assert np.all(X[1:] >= ocp.x_lower - tol) and np.all(X[1:] <= ocp.x_upper + tol)
    assert np.all(W >= ocp.w_lower - tol) and np.all(W <= ocp.w_upper + tol)
    defects = [np.max(np.abs(ocp.step(X[k], W[k], p) - X[k + 1])) for k in range(ocp.N)]
    assert max(defects) < 1e-7
    assert np.linalg.norm(ocp.cost.path_error(X[1])) < 1e-5
    assert X[-1, 4] >= X[0, 4]  # the plan moves forward along the path (or stays)


def _closed_loop(name, bound, overrides=(), duration=0.2):
    s = load_scenario(name, list(overrides))
    r = simulate(s, duration=duration)
    summary, log = r.summary, r.log
    assert summary["solver_failures"] == 0
    assert summary["mean_path_error_after_0.1s_m"] <= bound
    assert summary["theta_dot_min"] >= -1e-9 and summary["theta_dot_max"] <= 0.4 + 1e-9
    assert summary["max_abs_u_over_bound"] <= 1.0 + 1e-9
    assert np.all(np.abs(log["u"]) <= np.asarray(s.controller.u_bound) + 1e-9)
    assert summary["theta_end"] > summary["theta_start"]
    return summary


def test_closed_loop_circle_pf_table_5_1():
    _closed_loop("circle_pf", 3.444e-6)


def test_closed_loop_sine_pf_table_5_1():
    _closed_loop("sine_pf", 1.284e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name, bound, overrides", [
    ("circle_pf", 3.444e-6, ("path.center=[0.42,0.5]", "path.radius=0.08")),
    ("sine_pf", 1.284e-6, ("path.amplitude=0.02",)),
    ("sine_pf", 1.284e-6, ("path.amplitude=0.02", "path.start=[0.5,0.35]")),
])
def test_snopt_closed_loop_on_other_paths_0_3_s(name, bound, overrides):
    """With 100 major iterations the start from rest on the 0.02 sine hit SNOPT's limit 5
    times (fallbacks); the default of 300 has none."""
    _closed_loop(name, bound, overrides, duration=0.3)


def test_parameters_are_an_argument_not_state():
    """p goes into every evaluation: the same call with the same p gives the same numbers
    whatever was evaluated before, and the problem has no per-solve setter."""
    ocp, _ = _ocp("circle_force")
    assert not hasattr(ocp, "set_parameters")
    rng = np.random.default_rng(4)
    X = np.array([_state(ocp, theta=-5.0 + 0.01 * k, rng=rng) for k in range(ocp.N + 1)])
    W = rng.uniform(-1.0, 1.0, (ocp.N, ocp.nu))
    p1 = ocp.parameters(X[0, :2], X[0, 4], np.array([-3.0, 8.0]))
    p2 = ocp.parameters(X[0, :2], X[0, 4], np.array([2.0, -1.0]), gamma_reference=0.003)
    first = ocp.linearize(X, W, p1)
    other = ocp.linearize(X, W, p2)
    again = ocp.linearize(X, W, p1)
    for a, c in zip(first, again, strict=True):
        assert np.array_equal(a, c)
    assert not np.array_equal(first[0], other[0])  # the held force moves the prediction
    assert np.array_equal(ocp.cost.input_reference(p1), -np.r_[p1[P_TAU], 0.0])


def test_every_solver_implements_the_solver_protocol():
    from mpfc_drake.ocp.solution import Solver
    from mpfc_drake.solvers.nlp import NlpSolver
    from mpfc_drake.solvers.rti import RtiSolver

    ocp, _ = _ocp("circle_pf")
    for solver in (NlpSolver(ocp, "snopt"), NlpSolver(ocp, "ipopt"), RtiSolver(ocp)):
        assert isinstance(solver, Solver)
        assert solver.name in ("snopt", "ipopt", "rti")
        assert isinstance(solver.stats, dict) and isinstance(solver.last_qp_path, int)
