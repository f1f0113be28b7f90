"""n-joint rigid-body dynamics as CasADi expressions, generated from a Pinocchio model.

The controller's model (5.1) without gravity (the FRI adds g(q), SPEC 1):

    q'' = M(q)^-1 (tau - c(q, q') - tau_F(q')),        y = h(q) in the base frame (5.2b),

built by the articulated-body algorithm (Featherstone, Rigid Body Dynamics Algorithms, 2008,
Table 7.1; the local-frame form of Pinocchio's ``aba``) over the model's kinematic tree: each
joint's placement in its parent, its revolute axis, each body's spatial inertia, all read from
the Pinocchio model (fixed joints already merged by the URDF parser). No closed form is
derived by hand, so one mechanism covers the seven-joint LWR IV and its planar two-joint
configuration (tests/test_arm_dynamics.py: equal to ocp/arm_model.PlanarArmModel to 1e-9;
arm/pinocchio_check.py compares it with Pinocchio's own algorithms).

Spatial vectors are 6-vectors (linear; angular), as in Pinocchio. A placement (R, p) maps a
child frame's coordinates to its parent's: x_parent = R x_child + p.

The derivatives the real-time iteration needs take the inverse-dynamics route (Carpentier and
Mansard, RSS 2018, the way Pinocchio's computeABADerivatives goes): with ID(q, q', q'') = tau
the recursive Newton-Euler algorithm (RNEA, Featherstone Table 5.1) and M = dID/dq'',

    dq''/dq = -M^-1 dID/dq,   dq''/dq' = -M^-1 (dID/dq' + dtau_F/dq'),   dq''/dtau = M^-1,

with M^-1 by an LDL^T factorization of the symbolic M, and dID/d(q, q'), M by the analytical
recursion of arm/rnea_derivatives.py: 9.7k operations for the 7 joints, against 14.1k with
CasADi's algorithmic differentiation of the RNEA and 20.2k of the ABA (N = 10 horizon:
320 -> 231 us median; 187 us built with -O3 -march=native, the default of ocp/horizon.py's
horizon_function; benchmarks/bench_lwr7_model.py).

The expressions are CasADi SX: arm/discretization.py integrates them over one shooting
interval, ocp/horizon.py compiles them to C (ocp/codegen.py).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from mpfc_drake.arm.friction import JointFriction
from mpfc_drake.arm.rnea_derivatives import rnea_derivatives
from mpfc_drake.arm.spatial_algebra import (
    act_force,
    act_inertia,
    act_inv_motion,
    axis_rotation,
    force_cross,
    motion_cross,
)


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
        Mansard (arm/rnea_derivatives.py), then a common subexpression elimination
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
