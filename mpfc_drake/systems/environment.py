"""The tool point against a compliant environment (Ch. 3.4): one contact block, whose
surface is the path-shaped wall of the planar arm or a ball or table in space.

:class:`ContactLaw` gives the normal force f_n(delta, delta', t) of a penetration delta
(Kelvin-Voigt (3.9), Hunt-Crossley (3.24), the ball's depth table); :class:`ToolContact` is
the Drake block that evaluates it at the tool point y = h(q) and applies J(q)^T f to the
plant. The environment it holds supplies the geometry and the arithmetic of one surface:

* :class:`PathWall`, the planar surface shaped like the path (Sec. 5.2.2): the path shifted
  by an offset o(theta) towards the material on the side ``side * n(theta)``. For the
  nearest path parameter theta* (2.28)

      delta = side * n(theta*)^T (y - p(theta*)) - o(theta*),

  and the wall pushes back along -side * n with f_n, plus Coulomb friction along the
  tangent (3.10). It runs at every integrator stage, so it is scalar arithmetic: the arm's
  closed-form tool kinematics and, on a circle of whole laps, the nearest point in closed
  form.
* :class:`SolidSurface`, a :class:`~mpfc_drake.paths.Ball` or :class:`~mpfc_drake.paths.Table`
  in the base frame: delta = penetration(y), delta' = -N^T y' along the outward normal N at
  y, f = f_n N - mu f_n tanh(|v_t| / v_s) v_t / |v_t| with v_t = y' - (N^T y') N (3.9, 3.10).
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING

import numpy as np
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem

from mpfc_drake.config import ConfigError, EnvironmentConfig
from mpfc_drake.paths import Ball, Circle, Line, Path, Table

if TYPE_CHECKING:
    from mpfc_drake.lwr7.robot import Lwr7Model
    from mpfc_drake.robot import RobotModel

#: Points of the generic nearest point's first guess (2.28) (Path.nearest's ``samples``).
NEAREST_SAMPLES = 100
#: The laws of ContactLaw that apply to a surface given by its geometry (a ball, a table).
SURFACE_LAWS = ("spring", "hunt_crossley", "ball")


class ContactLaw:
    """Normal force f_n(delta, delta_dot, t) >= 0 [N] for a penetration delta [m]."""

    def __init__(self, config: EnvironmentConfig):
        self.c = config
        if config.kind == "ball":
            self._depths = np.asarray(config.depth_table, dtype=float)
            self._k_table = np.asarray(config.stiffness_table, dtype=float)
        sched = np.asarray(config.stiffness_schedule, dtype=float).reshape(-1, 2)
        self._sched_t, self._sched_k = sched[:, 0], sched[:, 1]
        #: (k_e [N/m], d [N s/m]) when f_n = k_e delta + d delta' (3.9) has constant
        #: coefficients (no schedule, sinusoid, depth table, nor Hunt-Crossley), else None:
        #: the integrator's stages then skip stiffness() (the same arithmetic).
        constant = (config.kind not in ("hunt_crossley", "ball") and not sched.size
                    and not config.stiffness_amplitude > 0.0)
        self.constant_kelvin_voigt = ((float(config.stiffness), config.damping) if constant
                                      else None)
        #: False when f_n depends on (delta, delta') alone: no schedule, no sinusoid.
        self.time_varying = bool(sched.size) or config.stiffness_amplitude > 0.0

    def base_stiffness(self, t: float) -> float:
        """k_e(t) [N/m] before the depth table and the sinusoid: environment.stiffness, or the
        piecewise-constant environment.stiffness_schedule entry in force at t."""
        if not self._sched_t.size:
            return self.c.stiffness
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
        kv = self.constant_kelvin_voigt
        if kv is not None:  # (3.9) with constant coefficients: the arithmetic below, direct
            return max(kv[0] * delta + kv[1] * delta_dot, 0.0)
        c = self.c
        if c.kind == "hunt_crossley":
            xn = delta**c.hunt_crossley_exponent
            f = self.stiffness(t) * xn + c.damping * xn * delta_dot  # (3.24)
        else:
            f = self.stiffness(t, delta) * delta + c.damping * delta_dot  # (3.9) Kelvin-Voigt
        return max(f, 0.0)


class PathWall:
    """The planar arm's wall shaped like the path: (y, J, f, delta) of a state in scalar
    arithmetic (path-plane coordinates, SI). ``has_surface`` False (environment.kind none
    or drake_point): the tool kinematics only, no force."""

    nq = 2
    dim = 2

    def __init__(self, robot: RobotModel, path: Path, config: EnvironmentConfig):
        self._path = path
        self._kinematics = robot.closed_form
        self._side = float(config.side)
        self.has_surface = config.kind not in ("none", "drake_point")
        # A circle of whole laps whose offset o(theta) repeats every lap: closed-form (2.28).
        span = (path.theta_max - path.theta_min) / (2 * math.pi)
        lap_circle = (isinstance(path, Circle) and path.radius > 0.0
                      and span >= 1.0 - 1e-12 and abs(span - round(span)) < 1e-9
                      and (config.radius_variation == 0.0
                           or float(config.radius_variation_lobes).is_integer()))
        # The lap circle's (c1, c2, r, theta_min) [m, m, m, rad] as Python floats: numpy
        # scalars would make each stage's arithmetic several times slower. None: the
        # generic nearest point (Path.nearest).
        self._circle = ((*map(float, path.center), path.radius, float(path.theta_min))
                        if lap_circle else None)
        # A line's tangent (4.5) and normal (4.6) are the same at every theta.
        self._line_frame = ((*path.tangent(path.theta_min).tolist(),
                             *path.normal(path.theta_min).tolist())
                            if isinstance(path, Line) else None)

    @staticmethod
    def surface_offset(theta: float, config: EnvironmentConfig) -> float:
        """o(theta) [m]: the offset and the ball's inhomogeneous radius (Sec. 5.2.2)."""
        if config.radius_variation == 0.0:
            return config.surface_offset
        return config.surface_offset + config.radius_variation * math.sin(
            config.radius_variation_lobes * theta)

    def contact(self, x: list[float], t: float, law: ContactLaw, config: EnvironmentConfig,
                touching: bool):
        """((y1, y2), ((J11, J12), (J21, J22)), (f1, f2), delta) of the state x = (q, q')
        at t; ``touching`` False: the surface is gone (zero force, delta -1)."""
        q1, q2, v1, v2 = x
        y1, y2, j11, j12, j21, j22 = self._kinematics.scalar(q1, q2)
        y, J = (y1, y2), ((j11, j12), (j21, j22))
        if not touching:
            return y, J, (0.0, 0.0), -1.0
        theta, (p1, p2, t1, t2, n1, n2) = self._nearest_frame(y1, y2)
        side = self._side
        delta = side * (n1 * (y1 - p1) + n2 * (y2 - p2)) - self.surface_offset(theta, config)
        if delta <= 0.0:
            return y, J, (0.0, 0.0), delta
        yd1, yd2 = j11 * v1 + j12 * v2, j21 * v1 + j22 * v2  # y' = J q'
        fn = law.normal_force(delta, side * (n1 * yd1 + n2 * yd2), t)
        # Coulomb friction along the tangent (3.10), sgn smoothed by tanh
        ft = config.friction * fn * math.tanh(
            (t1 * yd1 + t2 * yd2) / config.friction_smoothing_velocity) if config.friction else 0.0
        return y, J, (-side * fn * n1 - ft * t1, -side * fn * n2 - ft * t2), delta

    @staticmethod
    def generalized_force(J, f, tau: np.ndarray) -> None:
        """tau = J^T f [N m] in scalar arithmetic, written into ``tau`` (2,)."""
        (j11, j12), (j21, j22) = J
        tau[0], tau[1] = j11 * f[0] + j21 * f[1], j12 * f[0] + j22 * f[1]

    def _nearest_frame(self, y1: float, y2: float) -> tuple[float, tuple[float, ...]]:
        """theta* of (2.28) and (p1, p2, t1, t2, n1, n2): p(theta*), the unit tangent (4.5)
        and normal (4.6). On a circle (5.5b) of whole laps, in closed form: theta* is the
        angle of y about the centre in the first lap (Circle.nearest's choice),
        t = (cos, -sin) and n = R(pi/2) t = (sin, cos)."""
        if self._circle is not None:
            c1, c2, r, lo = self._circle
            theta = math.atan2(y1 - c1, y2 - c2)
            theta += 2 * math.pi * math.ceil((lo - theta) / (2 * math.pi))  # into [lo, lo + 2 pi)
            s, c = math.sin(theta), math.cos(theta)
            return theta, (c1 + r * s, c2 + r * c, c, -s, s, c)
        path = self._path
        theta = path.nearest((y1, y2), samples=NEAREST_SAMPLES)  # its first guess's grid cached
        # Python floats, not numpy scalars: the arithmetic that follows is scalar.
        terms = path.scalar_terms(theta)
        p1, p2 = terms[:2] if terms is not None else path.position(theta).tolist()
        if self._line_frame is not None:
            return theta, (p1, p2, *self._line_frame)
        return theta, (p1, p2, *path.tangent(theta).tolist(), *path.normal(theta).tolist())


class SolidSurface:
    """A ball or a table in the base frame against the n-joint arm's tool point: (y, J, f,
    delta) of a state (arrays, SI). ``surface`` None: free space (no force)."""

    dim = 3

    def __init__(self, robot: Lwr7Model, surface: Ball | Table | None,
                 config: EnvironmentConfig):
        if surface is not None and config.kind not in SURFACE_LAWS:
            raise ConfigError(f"environment.kind: must be one of {', '.join(SURFACE_LAWS)} "
                              f"for a ball or table surface, got {config.kind!r}")
        self._robot = robot
        self.surface = surface
        self.nq = robot.nq
        self.has_surface = surface is not None
        # The surface's numbers as Python floats for the stages' scalar arithmetic: the
        # ball's (c1, c2, c3, r) [m] or the table's (n1, n2, n3, p1, p2, p3) [-, m].
        self._ball = ((*map(float, surface.center), float(surface.radius))
                      if isinstance(surface, Ball) else None)
        self._table = ((*map(float, surface.normal), *map(float, surface.point))
                       if isinstance(surface, Table) else None)

    def contact(self, x: list[float], t: float, law: ContactLaw, config: EnvironmentConfig,
                touching: bool):
        """(y (3,), J (3, n), f (3,), delta) of the state x = (q, q') at t."""
        nq = self.nq
        q = np.asarray(x[:nq])
        y = self._robot.tool_position(q)
        J = self._robot.tool_jacobian(q)
        if not touching:
            return y, J, np.zeros(3), -1.0
        # Python floats: numpy on 3-vectors costs more than their arithmetic (the operations
        # of paths.Ball / paths.Table and of the vector form below, in their order: the same
        # values to the last bit).
        y1, y2, y3 = y.tolist()
        if self._ball is not None:
            c1, c2, c3, r = self._ball
            e1, e2, e3 = y1 - c1, y2 - c2, y3 - c3
            rho = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
            delta = r - rho  # Ball.penetration
        else:
            n1, n2, n3, p1, p2, p3 = self._table
            delta = n1 * (p1 - y1) + n2 * (p2 - y2) + n3 * (p3 - y3)  # Table.penetration
        if delta <= 0.0:
            return y, J, np.zeros(3), delta
        if self._ball is not None:
            n1, n2, n3 = e1 / rho, e2 / rho, e3 / rho  # Ball.outward_normal
        d1, d2, d3 = (J @ np.asarray(x[nq:])).tolist()  # y' = J q'
        nd = n1 * d1 + n2 * d2 + n3 * d3  # N^T y'
        fn = law.normal_force(delta, -nd, t)  # (3.9) / (3.24)
        f1, f2, f3 = fn * n1, fn * n2, fn * n3
        w1, w2, w3 = d1 - nd * n1, d2 - nd * n2, d3 - nd * n3  # v_t = y' - (N^T y') N
        speed = math.sqrt(w1 * w1 + w2 * w2 + w3 * w3)
        if config.friction > 0.0 and speed > 0.0:  # (3.10), smoothed sgn
            c = config.friction * fn * math.tanh(speed / config.friction_smoothing_velocity)
            f1, f2, f3 = f1 - c * w1 / speed, f2 - c * w2 / speed, f3 - c * w3 / speed
        return y, J, np.array((f1, f2, f3)), delta

    @staticmethod
    def generalized_force(J, f, tau: np.ndarray) -> None:
        """tau = J^T f [N m], written into ``tau`` (n,)."""
        np.matmul(J.T, f, out=tau)


class ToolContact(LeafSystem):
    """The tool point against a compliant environment (a :class:`PathWall`, or a
    :class:`SolidSurface`: a ball or a table).

    .. pydrake_system::

        name: ToolContact
        input_ports:
        - state
        output_ports:
        - generalized_force
        - contact_force
        - tool_position
        - penetration

    state: the plant's (q, q') (2 n). contact_force: the environment's force on the tool [N]
    (path-plane coordinates for the wall, the base frame in space). generalized_force:
    J(q)^T contact_force [N m] (n,), into the plant's applied generalized force.
    tool_position: y = h(q) [m]. penetration: delta [m] (negative: no contact).
    contact_loss_windows: [(start, end), ...] [s] in which the surface is gone (faults).
    """

    def __init__(self, environment: PathWall | SolidSurface, config: EnvironmentConfig,
                 contact_loss_windows: list[tuple[float, float]] | None = None):
        super().__init__()
        self.environment = environment
        self._config = config
        self._law = ContactLaw(config)
        n, m = environment.nq, environment.dim
        self._state_port = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("generalized_force", n, self._calc_tau)
        self.DeclareVectorOutputPort("contact_force", m, self._calc_force)
        self.DeclareVectorOutputPort("tool_position", m, self._calc_y)
        self.DeclareVectorOutputPort("penetration", 1, self._calc_depth)
        # The last force-law evaluation, keyed by [q, v] and t: the integrator's first stage
        # of a step sees the state that the samplers and loggers read at t_k, so one
        # evaluation serves both. t is part of the key only when the force depends on it
        # (_timed): otherwise stages that see the same state (an arm at rest) share one. Its
        # J^T f (_tau) is derived once, when _calc_tau first asks for it (_tau_fresh).
        self._memo_key: list | None = None
        self._memo: tuple | None = None
        self._tau = np.zeros(n)
        self._tau_fresh = False
        self.contact_loss_windows: list[tuple[float, float]] = list(contact_loss_windows or [])
        #: Evaluations of the force law so far (diagnostics: one per integrator stage).
        self.num_contact_evaluations = 0
        self._drawn_port = None  # declare_drawn_input
        self._drawn: tuple[float, ...] | None = None

    @property
    def has_surface(self) -> bool:
        """False without a surface (environment.kind none, drake_point; no ball or table):
        this block's force is then zero."""
        return self.environment.has_surface

    def surface_offset(self, theta: float) -> float:
        """o(theta) [m] of the path-shaped wall (Sec. 5.2.2)."""
        return self.environment.surface_offset(theta, self._config)

    def declare_drawn_input(self, keys: tuple[str, ...]) -> None:
        """A ``drawn`` input of ``keys`` (environment.stiffness [N/m],
        environment.surface_offset [m]) drawn in the context (systems/scenario_draws.py):
        the force law takes them when the simulation is initialized (the values are latched
        then and hold for the run)."""
        self._config = copy.copy(self._config)  # the block's own: the scenario's stays
        self._drawn_names = [k.split(".", 1)[1] for k in keys]
        self._drawn_port = self.DeclareVectorInputPort("drawn", len(keys))
        self.DeclareInitializationPublishEvent(self._follow_drawn)

    def _follow_drawn(self, context: Context):
        """The force law of the context's drawn values (rebuilt when they change)."""
        values = tuple(self._drawn_port.Eval(context).tolist())
        if values != self._drawn:
            for name, value in zip(self._drawn_names, values, strict=True):
                setattr(self._config, name, value)
            self._law = ContactLaw(self._config)
            self._memo_key = None
            self._drawn = values
        return EventStatus.Succeeded()

    def set_stiffness(self, stiffness_N_per_m: float) -> None:
        """Step environment.stiffness k_e [N/m] from now on, between two AdvanceTo calls of a
        running simulation (compare's stiffness_step task): the force law is rebuilt from the
        changed settings (it holds its constants) and the memo is cleared. The controller
        keeps its own copy of the settings."""
        self._config.stiffness = float(stiffness_N_per_m)
        self._law = ContactLaw(self._config)
        self._memo_key = None

    def _timed(self) -> bool:
        """True when the force depends on t (contact_loss_windows, a time-varying
        stiffness): t is then part of the memo's key."""
        return self._law.time_varying or bool(self.contact_loss_windows)

    def _contact(self, x: list[float], t: float, key: list[float]):
        """The environment's (y, J, f, delta) at the state x = (q, q') and t [s] (0.0 from
        the ports when the force does not depend on it), evaluated again only when ``key``
        (x, and t when _timed) changed."""
        if key != self._memo_key:
            self.num_contact_evaluations += 1
            windows = self.contact_loss_windows
            gone = windows and any(a <= t < b for a, b in windows)
            self._memo = self.environment.contact(x, t, self._law, self._config,
                                                  self.environment.has_surface and not gone)
            self._memo_key = key
            self._tau_fresh = False
        return self._memo

    def evaluate(self, q: np.ndarray, v: np.ndarray, t: float):
        """(y, J, f_on_tool, delta) as arrays for the arm state (q, v) at time t [s]."""
        x = [*np.asarray(q, dtype=float).tolist(), *np.asarray(v, dtype=float).tolist()]
        t = float(t)
        y, J, f, delta = self._contact(x, t, [*x, t] if self._timed() else x)
        return np.array(y), np.array(J), np.array(f), delta

    def _scalars(self, context: Context):
        """_contact at the context's state and time."""
        x = self._state_port.Eval(context).tolist()
        if self._timed():
            t = context.get_time()
            return self._contact(x, t, [*x, t])
        return self._contact(x, 0.0, x)

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        # This runs at every integrator stage, so it is _scalars inlined: one Eval to Python
        # floats, t read only when the force depends on it, and J^T f derived once a memo.
        x = self._state_port.Eval(context).tolist()
        t, key = 0.0, x
        if self._law.time_varying or self.contact_loss_windows:
            t = context.get_time()
            key = [*x, t]
        _, J, f, _ = self._contact(x, t, key)
        if not self._tau_fresh:
            self.environment.generalized_force(J, f, self._tau)
            self._tau_fresh = True
        output.set_value(self._tau)

    def _calc_force(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(np.asarray(self._scalars(context)[2]))

    def _calc_y(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(np.asarray(self._scalars(context)[0]))

    def _calc_depth(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._scalars(context)[3])


def PathSurfaceEnvironment(robot: RobotModel, path: Path, config: EnvironmentConfig,  # noqa: N802
                           contact_loss_windows: list[tuple[float, float]] | None = None
                           ) -> ToolContact:
    """The contact block of the planar arm: the tool against the path-shaped wall."""
    return ToolContact(PathWall(robot, path, config), config, contact_loss_windows)


def SurfaceContact(robot: Lwr7Model, surface: Ball | Table | None, config: EnvironmentConfig,  # noqa: N802
                   contact_loss_windows: list[tuple[float, float]] | None = None
                   ) -> ToolContact:
    """The contact block of the seven-joint arm: the tool against a ball or a table (None:
    free space)."""
    return ToolContact(SolidSurface(robot, surface, config), config, contact_loss_windows)
