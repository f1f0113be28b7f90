"""The n-joint CasADi dynamics generated from the Pinocchio tree, against Pinocchio itself
(ABA, its analytical derivatives, the frame Jacobian) and against the planar closed form."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from mpfc_drake.arm.discretization import rk4_interval
from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.arm.pinocchio_check import check_against_pinocchio, pinocchio_reference
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.ocp.arm_model import PlanarArmModel
from mpfc_drake.ocp.horizon import horizon_function
from mpfc_drake.robot import JointFriction, RobotModel

TOL = 1e-9  # relative, the bar


def _friction(n):
    return JointFriction(np.linspace(0.2, 0.8, n), np.linspace(0.1, 0.4, n), 0.02)


@pytest.mark.parametrize("friction", [False, True])
def test_seven_joint_dynamics_equal_pinocchio(friction):
    robot = Lwr7Model(tool_length=0.05)
    dyn = ArmDynamics(robot.model, robot.tool_frame, _friction(7) if friction else None)
    errors = check_against_pinocchio(dyn, robot.model, robot.tool_frame, samples=12, seed=1)
    assert max(errors.values()) < TOL, errors


def test_planar_dynamics_equal_pinocchio_and_the_planar_closed_form():
    robot = RobotModel(tool_length=0.05, with_gravity=False)
    friction = _friction(2)
    dyn = ArmDynamics(robot.model, robot.tool_frame, friction)
    errors = check_against_pinocchio(dyn, robot.model, robot.tool_frame, samples=12, seed=2)
    assert max(errors.values()) < TOL, errors

    planar = PlanarArmModel(robot, friction)
    q, v, tau = ca.SX.sym("q", 2), ca.SX.sym("v", 2), ca.SX.sym("tau", 2)
    y3 = dyn.tool_position(q)  # base frame; the plane's coordinates: (x, z) from joint 2's axis
    y_plane = ca.vertcat(y3[0] - robot.origin[0], y3[2] - robot.origin[2])
    pairs = [(dyn.acceleration(q, v, tau), planar.acceleration(q, v, tau)),
             (y_plane, planar.tool_position(q))]
    x = ca.vertcat(q, v, tau)
    outs = []
    for ours, theirs in pairs:
        outs += [ours, theirs, ca.jacobian(ours, x), ca.jacobian(theirs, x)]
    f = ca.Function("planar_vs_generic", [q, v, tau], outs)
    rng = np.random.default_rng(4)
    for _ in range(10):
        vals = [np.asarray(o.full()) for o in f(rng.uniform(-2.0, 2.0, 2),
                                                 rng.uniform(-1.0, 1.0, 2),
                                                 rng.uniform(-10.0, 10.0, 2))]
        for ours, theirs in zip(vals[0::2], vals[1::2], strict=True):
            assert np.max(np.abs(ours - theirs)) <= TOL * max(np.max(np.abs(theirs)), 1e-3)


def test_a_non_revolute_joint_is_refused():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slider")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    frame = model.addFrame(pin.Frame("tip", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match="not a revolute joint"):
        ArmDynamics(model, frame)


def _pinocchio_rk4(robot, x, u, h):
    """RK4 on Pinocchio's ABA with hand-chained exact sensitivities (the oracle)."""
    n = robot.nq

    def f(xs):
        acc, a_q, a_v, Minv, _, _ = pinocchio_reference(robot.model, robot.tool_frame,
                                                        xs[:n], xs[n:], u)
        fx = np.block([[np.zeros((n, n)), np.eye(n)], [a_q, a_v]])
        fu = np.vstack([np.zeros((n, n)), Minv])
        return np.concatenate([xs[n:], acc]), fx, fu

    xs, dx, du, ks = x, np.eye(2 * n), np.zeros((2 * n, n)), []
    for c in (0.0, 0.5, 0.5, 1.0):
        if ks:
            k, kx, ku = ks[-1]
            xs, dx, du = x + c * h * k, np.eye(2 * n) + c * h * kx, c * h * ku
        k, fx, fu = f(xs)
        ks.append((k, fx @ dx, fx @ du + fu))
    w = (1.0, 2.0, 2.0, 1.0)
    xn = x + h / 6 * sum(wi * k[0] for wi, k in zip(w, ks, strict=True))
    A = np.eye(2 * n) + h / 6 * sum(wi * k[1] for wi, k in zip(w, ks, strict=True))
    B = h / 6 * sum(wi * k[2] for wi, k in zip(w, ks, strict=True))
    ref = pinocchio_reference(robot.model, robot.tool_frame, xn[:n], xn[n:], u)
    return [xn, A, B, ref[4], ref[5]]


def test_rk4_interval_and_horizon_equal_pinocchio_rk4():
    robot = Lwr7Model()
    dyn = ArmDynamics(robot.model, robot.tool_frame)
    h = 0.003
    interval = rk4_interval(dyn, h)
    rng = np.random.default_rng(5)
    N = 3
    X = np.column_stack([np.r_[POSTURE_RAD + rng.uniform(-0.3, 0.3, 7), rng.uniform(-1, 1, 7)]
                         for _ in range(N)])
    U = rng.uniform(-5.0, 5.0, (7, N))
    horizon = horizon_function(dyn, N, h, compile=False)  # the VM: same numbers as the C
    xn, A, B, y, J = horizon(X, U)
    for k in range(N):
        ref = _pinocchio_rk4(robot, X[:, k], U[:, k], h)
        ours = [np.asarray(o.full()) for o in interval(X[:, k], U[:, k])]
        mapped = [xn[:, k], A[:, 14 * k:14 * (k + 1)], B[:, 7 * k:7 * (k + 1)], y[:, k],
                  J[:, 7 * k:7 * (k + 1)]]
        for o, m, r in zip(ours, mapped, ref, strict=True):
            scale = max(np.max(np.abs(r)), 1e-3)
            assert np.max(np.abs(o.reshape(r.shape) - r)) <= TOL * scale
            assert np.max(np.abs(np.reshape(m, r.shape) - r)) <= TOL * scale


@pytest.mark.slow
def test_compiled_horizon_equals_the_virtual_machine():
    """The C code of ocp/codegen.py (about 20 s to compile on first use, then cached)."""
    robot = Lwr7Model()
    dyn = ArmDynamics(robot.model, robot.tool_frame)
    compiled = horizon_function(dyn, 10, 0.003)
    assert compiled.compiled
    vm = horizon_function(dyn, 10, 0.003, compile=False)
    rng = np.random.default_rng(6)
    X = np.vstack([POSTURE_RAD[:, None] + rng.uniform(-0.3, 0.3, (7, 10)),
                   rng.uniform(-1.0, 1.0, (7, 10))])
    U = rng.uniform(-5.0, 5.0, (7, 10))
    for c, v in zip(compiled(X, U), vm(X, U), strict=True):
        np.testing.assert_allclose(c, v, rtol=1e-12, atol=1e-12)
