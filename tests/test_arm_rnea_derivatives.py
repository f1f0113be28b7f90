"""The analytical RNEA derivatives (Carpentier and Mansard 2018) on SX symbols, against
Pinocchio's computeRNEADerivatives and against CasADi's algorithmic differentiation."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.arm.rnea_derivatives import rnea_derivatives
from mpfc_drake.lwr7.robot import Lwr7Model
from mpfc_drake.robot import JointFriction, RobotModel

TOL = 1e-9  # relative, the bar


@pytest.mark.parametrize("robot", [Lwr7Model(tool_length=0.05),
                                   RobotModel(tool_length=0.05, with_gravity=False)],
                         ids=["lwr7", "planar"])
def test_rnea_derivatives_equal_pinocchio(robot):
    dyn = ArmDynamics(robot.model, robot.tool_frame)
    n = dyn.n
    q, v, a = (ca.SX.sym(s, n) for s in "qva")
    f = ca.Function("rnea_derivatives", [q, v, a], list(rnea_derivatives(dyn, q, v, a)))
    model = robot.model.copy()
    model.gravity = pin.Motion.Zero()
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(8):
        qs = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        vs, acc = rng.uniform(-1.0, 1.0, n), rng.uniform(-5.0, 5.0, n)
        tau = pin.rnea(model, data, qs, vs, acc).copy()
        pin.computeRNEADerivatives(model, data, qs, vs, acc)
        M = np.triu(data.M) + np.triu(data.M, 1).T
        for ours, ref in zip(f(qs, vs, acc), (tau, data.dtau_dq, data.dtau_dv, M), strict=True):
            ours = np.asarray(ours.full()).reshape(ref.shape)
            assert np.max(np.abs(ours - ref)) < TOL * np.max(np.abs(ref))


def test_analytic_route_equals_algorithmic_differentiation_and_is_smaller():
    robot = Lwr7Model()
    friction = JointFriction(np.linspace(0.2, 0.8, 7), np.linspace(0.1, 0.4, 7), 0.02)
    dyn = ArmDynamics(robot.model, robot.tool_frame, friction)
    q, v, u = (ca.SX.sym(s, 7) for s in "qvu")
    routes = {m: ca.Function(m, [q, v, u], list(dyn.acceleration_derivatives(q, v, u, m)))
              for m in ("analytic", "ad")}
    assert routes["analytic"].n_instructions() < 0.8 * routes["ad"].n_instructions()
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = (rng.uniform(-1.5, 1.5, 7), rng.uniform(-1.0, 1.0, 7), rng.uniform(-10, 10, 7))
        for a, b in zip(routes["analytic"](*x), routes["ad"](*x), strict=True):
            a, b = np.asarray(a.full()), np.asarray(b.full())
            assert np.max(np.abs(a - b)) < TOL * np.max(np.abs(b))
    with pytest.raises(ValueError, match="method: must be analytic or ad"):
        dyn.acceleration_derivatives(q, v, u, "finite_differences")
