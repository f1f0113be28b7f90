"""Compliant-contact environment whose surface coincides with the path (Ch. 3.4, Sec. 5.2.2).

The surface is the path shifted by an offset o(theta) towards the material, which lies on
the side ``side * n(theta)``. For the tool point y with nearest path parameter theta*
(2.28), the penetration depth is

    delta = side * n(theta*)^T (y - p(theta*)) - o(theta*),

and while delta > 0 the environment pushes the tool back along -side * n with the normal
force f_n of the chosen law, plus Coulomb friction along the tangent (3.10).

The force is evaluated at every integrator stage, so the evaluation is scalar arithmetic:
the tool kinematics of the planar arm in closed form (:class:`PlanarToolKinematics`, checked
against Pinocchio when built) and, on a circle, the nearest point's frame in closed form.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.config import EnvironmentConfig
from mpfc_drake.paths import Circle, Line, Path
from mpfc_drake.robot import RobotModel

#: Points of the generic nearest point's first guess (2.28) (Path.nearest's ``samples``).
NEAREST_SAMPLES = 100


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
        self._kinematics = robot.closed_form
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
        self._side = float(config.side)
        self._state_port = self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorOutputPort("generalized_force", 2, self._calc_tau)
        self.DeclareVectorOutputPort("contact_force", 2, self._calc_force)
        self.DeclareVectorOutputPort("tool_position", 2, self._calc_y)
        self.DeclareVectorOutputPort("penetration", 1, self._calc_depth)
        # The last force-law evaluation, keyed by (q1, q2, v1, v2, t): the integrator's first
        # stage of a step sees the state that the samplers and loggers read at t_k, so one
        # evaluation serves both. t is part of the key only when the force depends
        # on it (contact_loss_windows, a time-varying stiffness): otherwise it is 0.0, and
        # stages that see the same state (an arm at rest) share one evaluation.
        self._memo_key: tuple | None = None
        self._memo: tuple | None = None
        self._tau_key: list | None = None  # _calc_tau's: the key of its last J^T f, _tau
        self._tau = np.zeros(2)
        self.contact_loss_windows: list[tuple[float, float]] = []
        #: Evaluations of the force law so far (diagnostics: one per integrator stage).
        self.num_contact_evaluations = 0
        self._drawn_port = None  # declare_drawn_input
        self._drawn: tuple[float, ...] | None = None

    def declare_drawn_input(self, keys: tuple[str, ...]) -> None:
        """A ``drawn`` input of ``keys`` (environment.stiffness [N/m],
        environment.surface_offset [m]) drawn in the context (systems/scenario_draws.py):
        the force law of each context uses its values."""
        import copy

        self._config = copy.copy(self._config)  # the block's own: the scenario's stays
        self._drawn_names = [k.split(".", 1)[1] for k in keys]
        self._drawn_port = self.DeclareVectorInputPort("drawn", len(keys))

    def _follow_drawn(self, context: Context) -> None:
        """The force law of the context's drawn values (rebuilt when they change)."""
        values = tuple(self._drawn_port.Eval(context).tolist())
        if values != self._drawn:
            for name, value in zip(self._drawn_names, values, strict=True):
                setattr(self._config, name, value)
            self._law = ContactLaw(self._config)
            self._memo_key = self._tau_key = None
            self._drawn = values

    def set_stiffness(self, stiffness_N_per_m: float) -> None:
        """Step the wall's environment.stiffness k_e [N/m] from now on, between two
        AdvanceTo calls of a running simulation (compare's stiffness_step task): the force
        law is rebuilt from the changed settings (it holds its constants) and the memo is
        cleared. The controller keeps its own copy of the settings."""
        self._config.stiffness = float(stiffness_N_per_m)
        self._law = ContactLaw(self._config)
        self._memo_key = self._tau_key = None

    @property
    def has_surface(self) -> bool:
        """False for environment.kind none and drake_point: this block's force is then zero."""
        return self._active

    def surface_offset(self, theta: float) -> float:
        """o(theta) [m]: the offset and the ball's inhomogeneous radius (Sec. 5.2.2)."""
        c = self._config
        if c.radius_variation == 0.0:
            return c.surface_offset
        return c.surface_offset + c.radius_variation * math.sin(c.radius_variation_lobes * theta)

    def evaluate(self, q: np.ndarray, v: np.ndarray, t: float):
        """(y, J, f_on_tool, delta) for the arm state (q, v) at time t."""
        key = (*np.asarray(q, dtype=float).tolist(), *np.asarray(v, dtype=float).tolist(),
               float(t))
        y1, y2, j11, j12, j21, j22, f1, f2, delta = self._contact_memo(*key)
        return (np.array([y1, y2]), np.array([[j11, j12], [j21, j22]]), np.array([f1, f2]),
                delta)

    def _contact_memo(self, q1: float, q2: float, v1: float, v2: float, t: float):
        """_contact, evaluated again only when (q, v, t) changed."""
        key = (q1, q2, v1, v2, t if self._law.time_varying or self.contact_loss_windows
               else 0.0)
        if key != self._memo_key:
            self._memo = self._contact(q1, q2, v1, v2, t)
            self._memo_key = key
        return self._memo

    def _contact(self, q1: float, q2: float, v1: float, v2: float, t: float):
        """(y1, y2, J11, J12, J21, J22, f1, f2, delta): scalars, no array per call."""
        self.num_contact_evaluations += 1
        y1, y2, j11, j12, j21, j22 = self._kinematics.scalar(q1, q2)
        if not self._active or (self.contact_loss_windows and any(
                a <= t < b for a, b in self.contact_loss_windows)):
            return y1, y2, j11, j12, j21, j22, 0.0, 0.0, -1.0
        theta, (p1, p2, t1, t2, n1, n2) = self._nearest_frame(y1, y2)
        side = self._side
        delta = side * (n1 * (y1 - p1) + n2 * (y2 - p2)) - self.surface_offset(theta)
        if delta <= 0.0:
            return y1, y2, j11, j12, j21, j22, 0.0, 0.0, delta
        yd1, yd2 = j11 * v1 + j12 * v2, j21 * v1 + j22 * v2  # y' = J q'
        fn = self._law.normal_force(delta, side * (n1 * yd1 + n2 * yd2), t)
        c = self._config
        # Coulomb friction along the tangent (3.10), sgn smoothed by tanh
        ft = c.friction * fn * math.tanh((t1 * yd1 + t2 * yd2)
                                         / c.friction_smoothing_velocity) if c.friction else 0.0
        return (y1, y2, j11, j12, j21, j22, -side * fn * n1 - ft * t1, -side * fn * n2 - ft * t2,
                delta)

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

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        if self._drawn_port is not None:
            self._follow_drawn(context)
        # This runs at every integrator stage: the last J^T f is kept with its key [q1, q2,
        # v1, v2, t or 0.0] (_contact_memo's key, as a list: no tuple built on a repeat).
        x = self._state_port.Eval(context).tolist()  # floats: scalar arithmetic
        x.append(context.get_time() if self._law.time_varying or self.contact_loss_windows
                 else 0.0)
        if x != self._tau_key:
            _, _, j11, j12, j21, j22, f1, f2, _ = self._contact_memo(
                x[0], x[1], x[2], x[3], context.get_time())
            tau = self._tau
            tau[0] = j11 * f1 + j21 * f2  # J^T f
            tau[1] = j12 * f1 + j22 * f2
            self._tau_key = x
        output.SetFromVector(self._tau)

    def _scalars(self, context: Context) -> tuple[float, ...]:
        """_contact's scalars at the context's (q, v, t), memoized."""
        if self._drawn_port is not None:
            self._follow_drawn(context)
        q1, q2, v1, v2 = self._state_port.Eval(context).tolist()
        return self._contact_memo(q1, q2, v1, v2, context.get_time())

    def _calc_force(self, context: Context, output: BasicVector) -> None:
        r = self._scalars(context)
        output.SetAtIndex(0, r[6])
        output.SetAtIndex(1, r[7])

    def _calc_y(self, context: Context, output: BasicVector) -> None:
        r = self._scalars(context)
        output.SetAtIndex(0, r[0])
        output.SetAtIndex(1, r[1])

    def _calc_depth(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._scalars(context)[8])
