"""Compliant contact of the tool point with a ball or a table, for the seven-joint plant.

The normal force is the planar environment's law (mpfc_drake.systems.environment.ContactLaw:
Kelvin-Voigt spring-damper (3.9), Hunt-Crossley (3.24), or the ball's depth table), applied
along the surface's outward normal N at the tool point y (base frame):

    delta = penetration(y),  delta' = -N^T y',                            (Ch. 3.4)
    f = f_n(delta, delta') N - mu f_n tanh(|v_t| / v_s) v_t / |v_t|,       (3.9, 3.10)

with v_t = y' - (N^T y') N the tangential velocity, and tau_ext = J(q)^T f into the plant.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.config import ConfigError, EnvironmentConfig
from mpfc_drake.lwr7.robot import Lwr7Model
from mpfc_drake.lwr7.surfaces import Ball, Table
from mpfc_drake.systems.environment import ContactLaw

#: The laws of ContactLaw that apply to a surface given by its geometry.
SURFACE_LAWS = ("spring", "hunt_crossley", "ball")


class SurfaceContact(LeafSystem):
    """The tool point against a compliant ball or table.

    .. pydrake_system::

        name: SurfaceContact
        input_ports:
        - state
        output_ports:
        - generalized_force
        - contact_force
        - tool_position
        - penetration

    state: the plant's (q, q') (2n). contact_force: the environment's force on the tool [N],
    (3,) in the base frame. generalized_force: J(q)^T contact_force [N m] (n,), for the
    plant's applied generalized force. tool_position: y = h(q) [m] (3,). penetration: delta
    [m] (< 0: no contact). ``surface`` None: free space (zero force).
    """

    def __init__(self, robot: Lwr7Model, surface: Ball | Table | None,
                 config: EnvironmentConfig):
        super().__init__()
        if surface is not None and config.kind not in SURFACE_LAWS:
            raise ConfigError(f"environment.kind: must be one of {', '.join(SURFACE_LAWS)} "
                              f"for a ball or table surface, got {config.kind!r}")
        self._robot = robot
        self._surface = surface
        self._config = config
        self._law = ContactLaw(config)
        n = robot.nq
        self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("generalized_force", n, self._calc_tau)
        self.DeclareVectorOutputPort("contact_force", 3, self._calc_force)
        self.DeclareVectorOutputPort("tool_position", 3, self._calc_y)
        self.DeclareVectorOutputPort("penetration", 1, self._calc_depth)
        self._memo_key: bytes | None = None
        self._memo: tuple | None = None
        #: [(start, end), ...] [s] in which the surface is gone (contact_loss faults).
        self.contact_loss_windows: list[tuple[float, float]] = []
        self._drawn_port = None  # declare_drawn_input
        self._drawn: tuple[float, ...] | None = None

    def declare_drawn_input(self, keys: tuple[str, ...]) -> None:
        """A ``drawn`` input of ``keys`` (environment.stiffness [N/m]) drawn in the context
        (systems/scenario_draws.py): the force law of each context uses its values."""
        import copy

        self._config = copy.copy(self._config)  # the block's own: the scenario's stays
        self._drawn_names = [k.split(".", 1)[1] for k in keys]
        self._drawn_port = self.DeclareVectorInputPort("drawn", len(keys))

    def evaluate(self, q: np.ndarray, v: np.ndarray, t: float):
        """(y, J, f_on_tool, delta) for the arm state (q, v) at time t [s]."""
        key = np.concatenate([q, v, [t]]).tobytes()
        if key == self._memo_key:
            return self._memo
        y = self._robot.tool_position(q)
        J = self._robot.tool_jacobian(q)
        f = np.zeros(3)
        delta = -1.0
        if self._surface is not None and not any(a <= t < b
                                                 for a, b in self.contact_loss_windows):
            delta = self._surface.penetration(y)
            if delta > 0.0:
                N = self._surface.outward_normal(y)
                ydot = J @ v
                fn = self._law.normal_force(delta, -float(N @ ydot), t)  # (3.9) / (3.24)
                f = fn * N
                vt = ydot - (N @ ydot) * N
                speed = float(np.linalg.norm(vt))
                if self._config.friction > 0.0 and speed > 0.0:  # (3.10), smoothed sgn
                    f -= self._config.friction * fn * math.tanh(
                        speed / self._config.friction_smoothing_velocity) * vt / speed
        self._memo_key, self._memo = key, (y, J, f, delta)
        return self._memo

    def _eval(self, context: Context):
        if self._drawn_port is not None:  # the force law of the context's drawn values
            values = tuple(self._drawn_port.Eval(context).tolist())
            if values != self._drawn:
                for name, value in zip(self._drawn_names, values, strict=True):
                    setattr(self._config, name, value)
                self._law = ContactLaw(self._config)
                self._memo_key, self._drawn = None, values
        x = self.get_input_port(0).Eval(context)
        n = self._robot.nq
        return self.evaluate(x[:n], x[n:], context.get_time())

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        _, J, f, _ = self._eval(context)
        output.SetFromVector(J.T @ f)

    def _calc_force(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._eval(context)[2])

    def _calc_y(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._eval(context)[0])

    def _calc_depth(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([self._eval(context)[3]])
