"""n-joint rigid-body dynamics as CasADi expressions, generated from a Pinocchio model.

The controller's model (5.1) without gravity (the FRI adds g(q), SPEC 1):

    q'' = M(q)^-1 (tau - c(q, q') - tau_F(q')),        y = h(q) in the base frame (5.2b),

built by the articulated-body algorithm (Featherstone, Rigid Body Dynamics Algorithms, 2008,
Table 7.1; the local-frame form of Pinocchio's ``aba``) over the model's kinematic tree: each
joint's placement in its parent, its revolute axis, each body's spatial inertia, all read from
the Pinocchio model (fixed joints already merged by the URDF parser). No closed form is
derived by hand, so one mechanism covers the seven-joint LWR IV and its planar two-joint
configuration (tests/test_lwr7_dynamics.py: equal to ocp/arm_model.PlanarArmModel to 1e-9).

Spatial vectors are 6-vectors (linear; angular), as in Pinocchio. A placement (R, p) maps a
child frame's coordinates to its parent's: x_parent = R x_child + p.

The derivatives the real-time iteration needs take the inverse-dynamics route (Carpentier and
Mansard, RSS 2018, the way Pinocchio's computeABADerivatives goes): with ID(q, q', q'') = tau
the recursive Newton-Euler algorithm (RNEA, Featherstone Table 5.1) and M = dID/dq'',

    dq''/dq = -M^-1 dID/dq,   dq''/dq' = -M^-1 (dID/dq' + dtau_F/dq'),   dq''/dtau = M^-1,

with M^-1 by an LDL^T factorization of the symbolic M, and dID/d(q, q'), M by the analytical
recursion of lwr7/rnea_derivatives.py: 9.7k operations for the 7 joints, against 14.1k with
CasADi's algorithmic differentiation of the RNEA and 20.2k of the ABA (N = 10 horizon:
320 -> 231 us median; 187 us built with -O3 -march=native by lwr7/native.py, the default of
:func:`horizon_function`; benchmarks/bench_lwr7_model.py).

The expressions are CasADi SX; ocp/codegen.py compiles them to C (:func:`horizon_function`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from mpfc_drake.lwr7.native import NATIVE_FLAGS, NativeCompiledFunction
from mpfc_drake.lwr7.rnea_derivatives import rnea_derivatives
from mpfc_drake.lwr7.spatial import (
    act_force,
    act_inertia,
    act_inv_motion,
    axis_rotation,
    force_cross,
    motion_cross,
)
from mpfc_drake.ocp.codegen import CompiledFunction
from mpfc_drake.robot import JointFriction


class ArmDynamics:
    """q'' = M^-1 (tau - c - tau_F) (5.1, no gravity) and y = h(q) of a revolute serial arm.

    ``model``: a Pinocchio model whose joints are all one-axis revolute (RX/RY/RZ or
    RevoluteUnaligned); its ``gravity`` is ignored. ``tool_frame``: the Pinocchio frame id of
    the tool point. ``friction``: the joint friction tau_F(q') of (5.1), viscous plus
    tanh-smoothed Coulomb (mpfc_drake.robot.JointFriction), or None.
    """

    def __init__(self, model: pin.Model, tool_frame: int,
                 friction: JointFriction | None = None):
        self.n = model.nv
        self.m = 3  # y = h(q), the tool point in the base frame
        if model.nq != model.nv:
            raise ValueError("dynamics: every joint must be a one-axis revolute joint")
        self.parents = [int(model.parents[i]) - 1 for i in range(1, model.njoints)]
        self.placements = []   # (R, p) of joint i's frame in its parent joint's frame at q = 0
        self.axes = []         # the revolute axis in joint i's own frame
        self.inertias = []     # 6 x 6 spatial inertia of body i about joint i's origin
        q0 = pin.neutral(model)
        for i in range(1, model.njoints):
            joint = model.joints[i]
            jdata = joint.createData()
            joint.calc(jdata, q0)
            S = np.asarray(jdata.S).reshape(6, -1)
            if S.shape[1] != 1 or np.linalg.norm(S[:3]) > 0.0:
                raise ValueError(f"dynamics: joint {model.names[i]} is not a revolute joint")
            M = model.jointPlacements[i]
            self.placements.append((np.array(M.rotation), np.array(M.translation)))
            self.axes.append(S[3:, 0] / np.linalg.norm(S[3:, 0]))
            self.inertias.append(np.array(model.inertias[i].matrix()))
        frame = model.frames[tool_frame]
        self.tool_joint = int(frame.parentJoint) - 1
        self.tool_offset = np.array(frame.placement.translation)  # in the tool joint's frame
        self.friction = friction if friction is not None and not friction.is_zero else None

    # -- kinematics -------------------------------------------------------------------------
    def joint_transforms(self, q):
        """liMi(q_i) = placement_i * Rot(axis_i, q_i) for each joint: (R, p) pairs."""
        out = []
        for i in range(self.n):
            R0, p0 = self.placements[i]
            out.append((ca.mtimes(ca.DM(R0), axis_rotation(self.axes[i], q[i])), ca.DM(p0)))
        return out

    def tool_position(self, q):
        """y = h(q) (5.2b): the tool point in the base frame [m], (3, 1)."""
        X = self.joint_transforms(q)
        chain = []
        i = self.tool_joint
        while i >= 0:
            chain.append(i)
            i = self.parents[i]
        y = ca.DM(self.tool_offset)
        for i in chain:  # from the tool joint back to the base: x_parent = R x + p
            R, p = X[i]
            y = ca.mtimes(R, y) + p
        return y

    # -- dynamics ---------------------------------------------------------------------------
    def friction_torque(self, v):
        """tau_F(q') [N m] of (5.1): viscous plus tanh-smoothed Coulomb, or 0."""
        f = self.friction
        if f is None:
            return ca.DM.zeros(self.n)
        return ca.DM(f.viscous) * v + ca.DM(f.coulomb) * ca.tanh(v / f.smoothing_velocity)

    def acceleration(self, q, v, tau):
        """q'' (n, 1) of (5.1)-(5.2a) without g(q), by the articulated-body algorithm."""
        n = self.n
        X = self.joint_transforms(q)
        tau = tau - self.friction_torque(v)
        S = [ca.vertcat(ca.DM.zeros(3), ca.DM(a)) for a in self.axes]
        vel, c, IA, pA = [None] * n, [None] * n, [None] * n, [None] * n
        for i in range(n):  # pass 1, base to tip: velocities and bias terms
            R, p = X[i]
            vJ = S[i] * v[i]
            vel[i] = vJ if self.parents[i] < 0 else act_inv_motion(R, p, vel[self.parents[i]]) + vJ
            c[i] = motion_cross(vel[i], vJ)
            Ii = ca.DM(self.inertias[i])
            IA[i] = ca.SX(Ii)
            pA[i] = force_cross(vel[i], ca.mtimes(Ii, vel[i]))
        U, D, u = [None] * n, [None] * n, [None] * n
        for i in reversed(range(n)):  # pass 2, tip to base: articulated inertias
            U[i] = ca.mtimes(IA[i], S[i])
            D[i] = ca.dot(S[i], U[i])
            u[i] = tau[i] - ca.dot(S[i], pA[i])
            parent = self.parents[i]
            if parent >= 0:
                Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
                pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * (u[i] / D[i])
                R, p = X[i]
                IA[parent] = IA[parent] + act_inertia(R, p, Ia)
                pA[parent] = pA[parent] + act_force(R, p, pa)
        acc, qdd = [None] * n, [None] * n
        for i in range(n):  # pass 3, base to tip: accelerations (a_base = 0: no gravity)
            R, p = X[i]
            a = c[i] if self.parents[i] < 0 else act_inv_motion(R, p, acc[self.parents[i]]) + c[i]
            qdd[i] = (u[i] - ca.dot(U[i], a)) / D[i]
            acc[i] = a + S[i] * qdd[i]
        return ca.vertcat(*qdd)

    def inverse_dynamics(self, q, v, a):
        """ID(q, q', q'') = M q'' + c(q, q') [N m] (5.1, no gravity, no friction), by RNEA."""
        n = self.n
        X = self.joint_transforms(q)
        S = [ca.vertcat(ca.DM.zeros(3), ca.DM(ax)) for ax in self.axes]
        vel, acc, f = [None] * n, [None] * n, [None] * n
        for i in range(n):  # base to tip: body velocities, accelerations, forces
            R, p = X[i]
            parent = self.parents[i]
            vJ = S[i] * v[i]
            aJ = S[i] * a[i]  # S is constant in the joint frame
            if parent < 0:
                vel[i], acc[i] = vJ, aJ
            else:
                vel[i] = act_inv_motion(R, p, vel[parent]) + vJ
                acc[i] = act_inv_motion(R, p, acc[parent]) + aJ + motion_cross(vel[i], vJ)
            Ii = ca.DM(self.inertias[i])
            f[i] = ca.mtimes(Ii, acc[i]) + force_cross(vel[i], ca.mtimes(Ii, vel[i]))
        tau = [None] * n
        for i in reversed(range(n)):  # tip to base: joint torques
            tau[i] = ca.dot(S[i], f[i])
            parent = self.parents[i]
            if parent >= 0:
                R, p = X[i]
                f[parent] = f[parent] + act_force(R, p, f[i])
        return ca.vertcat(*tau)

    def mass_matrix(self, q):
        """M(q) [kg m^2] = dID/dq'' (ID is linear in q'')."""
        zero = ca.DM.zeros(self.n)
        a = ca.SX.sym("a", self.n)
        return ca.substitute(ca.jacobian(self.inverse_dynamics(q, zero, a), a), a, zero)

    def acceleration_derivatives(self, q, v, tau, method: str = "analytic"):
        """(q'', dq''/d(q, q'), dq''/dtau): q'' = M^-1 (tau - tau_F - c) and the derivatives
        of the module docstring (the same function as :meth:`acceleration`).

        ``method``: ``analytic``, dID/d(q, q') and M by the recursion of Carpentier and
        Mansard (lwr7/rnea_derivatives.py), then a common subexpression elimination
        (ca.cse) of the whole: 9.7k operations for the 7 joints; ``ad``, CasADi's
        algorithmic differentiation of the RNEA: 14.1k operations, kept for the checks."""
        n = self.n
        if method not in ("analytic", "ad"):
            raise ValueError(f"method: must be analytic or ad, got {method!r}")
        if method == "analytic":
            c, _, _, M = rnea_derivatives(self, q, v, ca.DM.zeros(n))
            Minv = _ldl_inverse(M)
            qdd = ca.mtimes(Minv, tau - self.friction_torque(v) - c)
            _, dID_dq, dID_dv, _ = rnea_derivatives(self, q, v, qdd)
            dID = ca.horzcat(dID_dq, dID_dv)
        else:
            Minv = _ldl_inverse(self.mass_matrix(q))
            c = self.inverse_dynamics(q, v, ca.DM.zeros(n))
            qdd = ca.mtimes(Minv, tau - self.friction_torque(v) - c)
            qs, vs, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
            ID = self.inverse_dynamics(qs, vs, a)
            dID_dx = ca.Function("dID", [qs, vs, a], [ca.jacobian(ID, ca.vertcat(qs, vs))])
            dID = dID_dx(q, v, qdd)  # evaluated at q'' = FD(q, q', tau)
        if self.friction is not None:
            vsym = ca.SX.sym("v", n)
            dF = ca.Function("dtauF", [vsym], [ca.jacobian(self.friction_torque(vsym), vsym)])
            dID = dID + ca.horzcat(ca.DM.zeros(n, n), dF(v))
        outs = [qdd, -ca.mtimes(Minv, dID), Minv]
        if method == "analytic" and isinstance(qdd, ca.SX):
            outs = ca.cse(outs)  # the two passes share the kinematics
        return tuple(outs)

    # -- one function for the checks --------------------------------------------------------
    def function(self, name: str = "arm_dynamics") -> ca.Function:
        """(q, v, tau) -> (q'' by ABA, dq''/dq, dq''/dv, dq''/dtau, y, dy/dq, q'' by
        M^-1 (tau - tau_F - c)), all dense; the derivatives of :meth:`acceleration_derivatives`."""
        n = self.n
        q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
        a, y = self.acceleration(q, v, tau), self.tool_position(q)
        qdd, d_dx, d_dtau = self.acceleration_derivatives(q, v, tau)
        outs = [a, d_dx[:, :n], d_dx[:, n:], d_dtau, y, ca.jacobian(y, q), qdd]
        return ca.Function(name, [q, v, tau], [ca.densify(o) for o in outs])


def _ldl_inverse(M):
    """M^-1 of a symmetric positive definite symbolic M by M = L D L^T (unrolled)."""
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] ** 2 * D[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)),
                                     ca.SX(0))) / D[j]
    columns = []
    for col in range(n):  # solve L D L^T x = e_col
        z = [None] * n
        for i in range(n):
            z[i] = (1.0 if i == col else 0.0) - sum((L[i][k] * z[k] for k in range(i)),
                                                     ca.SX(0))
        x = [None] * n
        for i in reversed(range(n)):
            x[i] = z[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
        columns.append(ca.vertcat(*x))
    return ca.horzcat(*columns)


def pinocchio_reference(model: pin.Model, tool_frame: int, q, v, tau,
                        friction: JointFriction | None = None) -> list[np.ndarray]:
    """Pinocchio's (q'', dq''/dq, dq''/dv, M^-1, y, dy/dq) without gravity, for the checks:
    aba, computeABADerivatives and the tool frame's LOCAL_WORLD_ALIGNED Jacobian."""
    model = model.copy()
    model.gravity = pin.Motion.Zero()
    data = model.createData()
    fric = np.zeros(model.nv) if friction is None else friction.torque(v)
    acc = pin.aba(model, data, q, v, tau - fric).copy()
    pin.computeABADerivatives(model, data, q, v, tau - fric)
    Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
    dv = data.ddq_dv.copy()
    if friction is not None:
        dv -= Minv * friction.derivative(v)[None, :]
    pin.forwardKinematics(model, data, q)
    y = pin.updateFramePlacement(model, data, tool_frame).translation.copy()
    J = pin.computeFrameJacobian(model, data, q, tool_frame, pin.LOCAL_WORLD_ALIGNED)[:3]
    return [acc, data.ddq_dq.copy(), dv, Minv, y, J.copy()]


def check_against_pinocchio(dynamics: ArmDynamics, model: pin.Model, tool_frame: int,
                            samples: int = 20, seed: int = 0) -> dict[str, float]:
    """Worst relative error max|ours - Pinocchio| / max|Pinocchio| of each quantity over
    ``samples`` random states (q inside the position limits, |q'| <= 1 rad/s,
    |tau| <= 10 N m)."""
    f = dynamics.function("arm_dynamics_check")
    rng = np.random.default_rng(seed)
    names = ("acceleration", "d_acc_dq", "d_acc_dv", "d_acc_dtau", "tool_position",
             "tool_jacobian", "acceleration_id")
    worst = dict.fromkeys(names, 0.0)
    n = dynamics.n
    for _ in range(samples):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        v, tau = rng.uniform(-1.0, 1.0, n), rng.uniform(-10.0, 10.0, n)
        ours = [np.asarray(o.full()) for o in f(q, v, tau)]
        ref = pinocchio_reference(model, tool_frame, q, v, tau, dynamics.friction)
        ref.append(ref[0])  # q'' again, for M^-1 (tau - tau_F - c)
        for key, o, r in zip(names, ours, ref, strict=True):
            err = np.max(np.abs(o.reshape(r.shape) - r)) / max(np.max(np.abs(r)), 1e-300)
            worst[key] = max(worst[key], float(err))
    return worst


def rk4_interval(dynamics: ArmDynamics, period_s: float, substeps: int = 1,
                 method: str = "analytic") -> ca.Function:
    """One shooting interval of the arm: x = (q, q') (2n), u = tau (n) ->
    (x_next, dx_next/dx, dx_next/du, y(q_next), dy/dq(q_next)), RK4 with ``substeps`` steps
    of period_s / substeps [s] (the integrator of ocp/horizon.py).

    The sensitivities are propagated stage by stage (dk_i/dx = f_x(x_i) dx_i/dx) through
    calls of one SX function (ArmDynamics.acceleration_derivatives): the same numbers as
    differentiating the whole inlined RK4 expression (to rounding), with fewer operations and
    a C file that compiles in seconds (the inlined expression took 8 minutes, 0.95 ms a call).
    """
    n = dynamics.n
    qs, vs, us = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("u", n)
    xs = ca.vertcat(qs, vs)
    f = ca.Function(f"arm{n}_acc", [xs, us],
                    list(dynamics.acceleration_derivatives(qs, vs, us, method)))
    ys = dynamics.tool_position(qs)
    out = ca.Function(f"arm{n}_output", [qs], [ys, ca.jacobian(ys, qs)])

    x, u = ca.MX.sym("x", 2 * n), ca.MX.sym("u", n)
    eye = ca.MX.eye(2 * n)
    h = period_s / substeps
    xn, A, B = x, eye, ca.MX(2 * n, n)
    for _ in range(substeps):
        ks, kxs, kus = [], [], []
        for c in (0.0, 0.5, 0.5, 1.0):  # the RK4 stages: x_i = x + c h k_{i-1}
            xi = xn if not ks else xn + c * h * ks[-1]
            xi_x = A if not ks else A + c * h * kxs[-1]
            xi_u = B if not ks else B + c * h * kus[-1]
            a, a_x, a_u = f(xi, u)
            ks.append(ca.vertcat(xi[n:], a))  # (q', q'') (5.2a)
            kxs.append(ca.vertcat(xi_x[n:, :], ca.mtimes(a_x, xi_x)))
            kus.append(ca.vertcat(xi_u[n:, :], ca.mtimes(a_x, xi_u) + a_u))
        xn = xn + h / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        A = A + h / 6.0 * (kxs[0] + 2 * kxs[1] + 2 * kxs[2] + kxs[3])
        B = B + h / 6.0 * (kus[0] + 2 * kus[1] + 2 * kus[2] + kus[3])
    y, J = out(xn[:n])
    return ca.Function(f"arm{n}_rk4_interval", [x, u],
                       [ca.densify(o) for o in (xn, A, B, y, J)])


def horizon_function(dynamics: ArmDynamics, horizon_steps: int, period_s: float,
                     substeps: int = 1, compile: bool = True,
                     method: str = "analytic",
                     flags: tuple[str, ...] | None = NATIVE_FLAGS,
                     expand: bool = False) -> CompiledFunction:
    """All ``horizon_steps`` intervals in one compiled call: X (2n, N), U (n, N) ->
    x_next (2n, N), A (2n, 2n N), B (2n, n N), y (3, N), dy/dq (3, n N) (ocp/codegen.py);
    ``method``: the derivative route of :meth:`ArmDynamics.acceleration_derivatives`;
    ``flags``: the C compiler's flags (lwr7/native.py), None for codegen's own -O2 build;
    ``expand``: the interval inlined into one SX body (its matrix products unrolled): 21 %
    faster for the 7 joints (187 -> 148 us, N = 10, -O3 -march=native), but its first
    compilation takes about a minute instead of about 10 s (then cached)."""
    interval = rk4_interval(dynamics, period_s, substeps, method)
    if expand:
        interval = interval.expand()
    mapped = interval.map(f"arm{dynamics.n}_horizon{horizon_steps}", "serial", horizon_steps,
                          [], [])
    if flags is None:
        return CompiledFunction(mapped, compile)
    return NativeCompiledFunction(mapped, compile, flags)
