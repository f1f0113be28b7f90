"""Compliant-contact environment whose surface coincides with the path (Ch. 3.4, Sec. 5.2.2).

The surface is the path shifted by an offset o(theta) towards the material, which lies on
the side ``side * n(theta)``. For the tool point y with nearest path parameter theta*
(2.28), the penetration depth is

    delta = side * n(theta*)^T (y - p(theta*)) - o(theta*),

and while delta > 0 the environment pushes the tool back along -side * n with the normal
force f_n of the chosen law, plus Coulomb friction along the tangent (3.10).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.config import EnvironmentConfig
from mpfc_drake.paths import Path
from mpfc_drake.robot import RobotModel


class ContactLaw:
    """Normal force f_n(delta, delta_dot, t) >= 0 [N] for a penetration delta [m]."""

    def __init__(self, config: EnvironmentConfig):
        self.c = config
        if config.kind == "ball":
            self._depths = np.asarray(config.depth_table, dtype=float)
            self._k_table = np.asarray(config.stiffness_table, dtype=float)
        sched = np.asarray(config.stiffness_schedule, dtype=float).reshape(-1, 2)
        self._sched_t, self._sched_k = sched[:, 0], sched[:, 1]

    def base_stiffness(self, t: float) -> float:
        """k_e(t) [N/m] before the depth table and the sinusoid: environment.stiffness, or the
        piecewise-constant environment.stiffness_schedule entry in force at t."""
        i = int(np.searchsorted(self._sched_t, t, side="right")) - 1
        return float(self._sched_k[i]) if i >= 0 else self.c.stiffness

    def stiffness(self, t: float, delta: float = 0.0) -> float:
        """Local stiffness [N/m]: k_e, varying in time (Fig. 5.9, stiffness_schedule), rising
        with depth (ball)."""
        c = self.c
        k0 = self.base_stiffness(t)
        k = k0
        if c.kind == "ball":
            # Sec. 5.2.2: tabulated stiffness, scaled so that the table's value at zero depth
            # is environment.stiffness; flat beyond the table's ends.
            k = np.interp(delta, self._depths, self._k_table) * k0 / self._k_table[0]
        if c.stiffness_amplitude > 0.0:
            k *= 1.0 + c.stiffness_amplitude / k0 * math.sin(
                2 * math.pi * c.stiffness_frequency * t)
        return float(k)

    def normal_force(self, delta: float, delta_dot: float, t: float) -> float:
        if delta <= 0.0:
            return 0.0
        c = self.c
        if c.kind == "hunt_crossley":
            xn = delta**c.hunt_crossley_exponent
            f = self.stiffness(t) * xn + c.damping * xn * delta_dot  # (3.24)
        else:
            f = self.stiffness(t, delta) * delta + c.damping * delta_dot  # (3.9) Kelvin-Voigt
        return max(f, 0.0)


class PathSurfaceEnvironment(LeafSystem):
    """The tool point against a compliant surface shaped like the path.

    .. pydrake_system::

        name: PathSurfaceEnvironment
        input_ports:
        - state
        output_ports:
        - generalized_force
        - contact_force
        - tool_position
        - penetration

    contact_force: force of the environment on the tool [N], path-plane coordinates.
    generalized_force: J(q)^T contact_force [N m], into the plant's applied generalized force.
    tool_position: y = h(q) [m] (5.2b). penetration: delta [m] (negative: no contact).
    contact_loss_windows: [(start, end), ...] [s] in which the surface is gone (faults).
    """

    def __init__(self, robot: RobotModel, path: Path, config: EnvironmentConfig):
        super().__init__()
        self._robot = robot
        self._path = path
        self._config = config
        self._law = ContactLaw(config)
        self._active = config.kind not in ("none", "drake_point")
        self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorOutputPort("generalized_force", 2, self._calc_tau)
        self.DeclareVectorOutputPort("contact_force", 2, self._calc_force)
        self.DeclareVectorOutputPort("tool_position", 2, self._calc_y)
        self.DeclareVectorOutputPort("penetration", 1, self._calc_depth)
        self._memo_key: bytes | None = None
        self._memo: tuple | None = None
        self.contact_loss_windows: list[tuple[float, float]] = []

    def surface_offset(self, theta: float) -> float:
        """o(theta) [m]: the offset and the ball's inhomogeneous radius (Sec. 5.2.2)."""
        c = self._config
        return c.surface_offset + c.radius_variation * math.sin(c.radius_variation_lobes * theta)

    def evaluate(self, q: np.ndarray, v: np.ndarray, t: float):
        """(y, J, f_on_tool, delta) for the arm state (q, v) at time t."""
        key = np.concatenate([q, v, [t]]).tobytes()
        if key == self._memo_key:
            return self._memo
        y = self._robot.tool_position(q)
        J = self._robot.tool_jacobian(q)
        f = np.zeros(2)
        delta = -1.0
        lost = any(a <= t < b for a, b in self.contact_loss_windows)
        if self._active and not lost:
            theta = self._path.nearest(y, samples=100)
            side = self._config.side
            n = self._path.normal(theta)
            t_hat = self._path.tangent(theta)
            delta = side * float(n @ (y - self._path.position(theta))) - self.surface_offset(theta)
            if delta > 0.0:
                ydot = J @ v
                fn = self._law.normal_force(delta, side * float(n @ ydot), t)
                vt = float(t_hat @ ydot)
                ft = self._config.friction * fn * math.tanh(
                    vt / self._config.friction_smoothing_velocity)  # (3.10), smoothed sgn
                f = -side * fn * n - ft * t_hat
        self._memo_key, self._memo = key, (y, J, f, delta)
        return self._memo

    def _eval(self, context: Context):
        x = self.get_input_port(0).Eval(context)
        return self.evaluate(x[:2], x[2:], context.get_time())

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        _, J, f, _ = self._eval(context)
        output.SetFromVector(J.T @ f)

    def _calc_force(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._eval(context)[2])

    def _calc_y(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._eval(context)[0])

    def _calc_depth(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([self._eval(context)[3]])
