"""Closed form of the planar LWR IV, identified from its Pinocchio model, as CasADi expressions.

Joints 2 and 4 have parallel axes, so without gravity the arm's dynamics depend on q4 only,
and exactly in the form (a 2-link chain: the kinetic energy is linear in cos q4, sin q4)

    M(q) = M0 + Mc cos q4 + Ms sin q4,        dM/dq4 = Ms cos q4 - Mc sin q4,
    M q'' + c(q, q') = tau - tau_F(q'),       c = q4' (dM/dq4) q' - 1/2 e4 q'^T (dM/dq4) q'

(Christoffel symbols of M), and the tool point is y = R(s2 q2) (a + R(s4 q4) b). M0, Mc, Ms,
a, b and the signs s2, s4 are read off Pinocchio (CRBA, forward kinematics) at three
configurations, and checked against Pinocchio's ABA, ABA derivatives and frame Jacobian at
random states when the model is built: a URDF without this structure is refused there.

Why by hand: the real-time iteration needs the dynamics and their exact derivatives at 40
points a sample. Pinocchio's Python bindings cost ~10 us a call; the closed form, compiled
with its CasADi derivatives (ocp/codegen.py), evaluates the whole horizon in a few us.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from mpfc_drake.robot import JointFriction, RobotModel


def _rot(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


class PlanarArmModel:
    """M(q4), c(q, q'), tau_F(q') and y = h(q) of the controller's model (no gravity):
    the arm model of ocp/model.py's protocol with n = 2 joints, m = 2 outputs."""

    n = 2  # joints 2 and 4
    m = 2  # y in path-plane coordinates

    def __init__(self, robot: RobotModel, friction: JointFriction | None = None,
                 check_tolerance: float = 1e-9):
        M_0 = robot.mass_matrix(np.array([0.0, 0.0]))
        M_pi = robot.mass_matrix(np.array([0.0, math.pi]))
        M_half = robot.mass_matrix(np.array([0.0, math.pi / 2]))
        self.M0 = 0.5 * (M_0 + M_pi)
        self.Mc = 0.5 * (M_0 - M_pi)
        self.Ms = M_half - self.M0
        geometry = robot.closed_form  # y = R(s2 q2) (a + R(s4 q4) b) (5.2b)
        self.a, self.b, self.s2, self.s4 = geometry.a, geometry.b, geometry.s2, geometry.s4
        self.friction = friction if friction is not None and not friction.is_zero else None
        self._check(robot, check_tolerance)

    # -- expressions ------------------------------------------------------------------------
    def mass_matrix(self, q4):
        return ca.DM(self.M0) + ca.DM(self.Mc) * ca.cos(q4) + ca.DM(self.Ms) * ca.sin(q4)

    def acceleration(self, q, v, tau):
        """q'' = M(q)^-1 (tau - tau_F(q') - c(q, q')) (5.1) without g (the FRI adds it)."""
        q4 = q[1]
        M = self.mass_matrix(q4)
        dM = ca.DM(self.Ms) * ca.cos(q4) - ca.DM(self.Mc) * ca.sin(q4)
        dMv = ca.mtimes(dM, v)
        c = v[1] * dMv - ca.vertcat(0, 0.5 * ca.dot(v, dMv))
        if self.friction is not None:
            f = self.friction
            tau = tau - (ca.DM(f.viscous) * v
                         + ca.DM(f.coulomb) * ca.tanh(v / f.smoothing_velocity))
        r = tau - c
        det = M[0, 0] * M[1, 1] - M[0, 1] ** 2
        return ca.vertcat(M[1, 1] * r[0] - M[0, 1] * r[1],
                          M[0, 0] * r[1] - M[0, 1] * r[0]) / det

    def tool_position(self, q):
        """y = h(q) in path-plane coordinates (5.2b)."""
        return ca.mtimes(_rot(self.s2 * q[0]),
                         ca.DM(self.a) + ca.mtimes(_rot(self.s4 * q[1]), ca.DM(self.b)))

    # -- the check against Pinocchio ----------------------------------------------------------
    def _check(self, robot: RobotModel, tol: float) -> None:
        q, v, tau = ca.SX.sym("q", 2), ca.SX.sym("v", 2), ca.SX.sym("tau", 2)
        a = self.acceleration(q, v, tau)
        y = self.tool_position(q)
        f = ca.Function("check", [q, v, tau],
                        [a, ca.jacobian(a, q), ca.jacobian(a, v), y, ca.jacobian(y, q)])
        rng = np.random.default_rng(0)
        worst = 0.0
        for _ in range(4):
            qs = rng.uniform(-2.0, 2.0, 2)
            vs = rng.uniform(-0.5, 0.5, 2)
            ts = rng.uniform(-5.0, 5.0, 2)
            ours = [np.asarray(o.full()) for o in f(qs, vs, ts)]
            fric = np.zeros(2) if self.friction is None else self.friction.torque(vs)
            acc, dq, dv, _ = robot.acceleration_derivatives(qs, vs, ts - fric)
            if self.friction is not None:
                Minv = np.linalg.inv(robot.mass_matrix(qs))
                dv = dv - Minv * self.friction.derivative(vs)[None, :]
            ref = [acc, dq, dv, robot.tool_position(qs), robot.tool_jacobian(qs)]
            for o, r in zip(ours, ref, strict=True):
                scale = max(1.0, float(np.max(np.abs(r))))
                worst = max(worst, float(np.max(np.abs(o.reshape(r.shape) - r))) / scale)
        if worst > tol:
            raise ValueError(f"robot: the planar arm does not have the two-link structure "
                             f"(closed form vs Pinocchio: {worst:.2e} relative)")
