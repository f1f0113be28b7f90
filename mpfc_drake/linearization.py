"""Drake's Linearize / FirstOrderTaylorApproximation on the station, checked first.

The station mixes continuous state (the plant) with discrete samplers (force sensor,
velocity estimator) and Python blocks (the contact law) that have no AutoDiffXd form: Drake's
Linearize asserts on the first and refuses the second deep inside. :func:`linearize` and
:func:`first_order_taylor_approximation` check a system first and raise
:class:`LinearizationError` naming what is wrong and what to linearize instead.

What to linearize: :class:`ContinuousStationView`, the station's continuous part — its
plant with the FRI's gravity compensation tau = u + g(q) (5.1) (so the actuation is u) and
the contact law's generalized force J(q)^T f (3.9) as its first-order expansion at the
operating point (central differences of the station's own environment block) — for either
arm; :func:`contact_operating_point` puts the planar arm at rest pressing a force on the
surface at a point of the path.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, System
from pydrake.systems.primitives import (
    AffineSystem,
    FirstOrderTaylorApproximation,
    Linearize,
)

from mpfc_drake.robot import add_robot
from mpfc_drake.systems.fri import compensate_gravity_exactly

#: Central-difference step of the contact law's expansion [rad, rad/s].
CONTACT_STEP = 1e-7


class LinearizationError(ValueError):
    """A system Drake's Linearize would abort on or refuse."""


def check_linearizable(system: System, context: Context) -> None:
    """Raise LinearizationError unless Drake's Linearize can take ``system`` at
    ``context``: its state all continuous or one discrete group of one period, no abstract
    state, and an AutoDiffXd form."""
    name = system.get_name() or type(system).__name__
    n_disc = context.num_discrete_state_groups()
    if context.num_abstract_states():
        raise LinearizationError(
            f"linearize: {name} has {context.num_abstract_states()} abstract states; "
            "linearize its continuous part (station.continuous_view(q))")
    if n_disc and context.num_continuous_states():
        raise LinearizationError(
            f"linearize: {name} has {n_disc} discrete state groups (sampled blocks: force "
            f"sensor, velocity estimator, controller) beside {context.num_continuous_states()}"
            " continuous states, which Drake's Linearize aborts on; linearize its continuous "
            "part (station.continuous_view(q)) or a discrete loop of one period "
            "(mpfc_drake.force_loop_margin)")
    if n_disc > 1:
        raise LinearizationError(
            f"linearize: {name} has {n_disc} discrete state groups; Drake's Linearize takes "
            "one (aborts on more): one LinearSystem for the sampled loop "
            "(mpfc_drake.force_loop_margin.sensed_admittance)")
    if n_disc:
        attribute = system.GetUniquePeriodicDiscreteUpdateAttribute()
        if attribute is None:
            raise LinearizationError(f"linearize: {name}'s discrete states are not updated "
                                     "by one periodic event of one period")
    if system.ToAutoDiffXdMaybe() is None:
        raise LinearizationError(
            f"linearize: {name} has no AutoDiffXd form (a block written in Python, such as "
            "the contact law or the controller); linearize station.continuous_view(q)")


def linearize(system: System, context: Context, input_port_index=None,
              output_port_index=None, **kwargs):
    """Drake's Linearize after :func:`check_linearizable` (the same arguments)."""
    check_linearizable(system, context)
    args = {k: v for k, v in (("input_port_index", input_port_index),
                              ("output_port_index", output_port_index)) if v is not None}
    return Linearize(system, context, **args, **kwargs)


def first_order_taylor_approximation(system: System, context: Context,
                                     input_port_index=None, output_port_index=None):
    """Drake's FirstOrderTaylorApproximation after :func:`check_linearizable`."""
    check_linearizable(system, context)
    args = {k: v for k, v in (("input_port_index", input_port_index),
                              ("output_port_index", output_port_index)) if v is not None}
    return FirstOrderTaylorApproximation(system, context, **args)


def _arm_plant(station) -> tuple[MultibodyPlant, object]:
    """A continuous plant of the station's arm with the FRI's exact gravity compensation
    (5.1): the same dynamics as the station's plant with its FRI."""
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, station.robot.tool_length, collision=False,
                         urdf=station.arm.urdf)
    compensate_gravity_exactly(plant, instance)  # tau = u + g(q) (5.1)
    plant.Finalize()
    return plant, instance


def contact_jacobian(station, x: np.ndarray, t: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(tau_c(x), d tau_c / dx): the environment's generalized force J^T f (3.9) [N m] at
    the arm state x = (q, v) and its Jacobian by central differences of the station's own
    environment block."""
    env = station.environment
    ctx = env.CreateDefaultContext()
    ctx.SetTime(t)
    state = env.GetInputPort("state")
    out = env.GetOutputPort("generalized_force")

    def tau(xx: np.ndarray) -> np.ndarray:
        state.FixValue(ctx, xx)
        return np.array(out.Eval(ctx), dtype=float)

    x = np.asarray(x, dtype=float)
    jac = np.empty((out.size(), x.size))
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = CONTACT_STEP
        jac[:, i] = (tau(x + dx) - tau(x - dx)) / (2.0 * CONTACT_STEP)
    return tau(x), jac


class ContinuousStationView(Diagram):
    """The station's continuous part at an operating point x0 = (q0, v0), linearizable:

        u --> plant (FRI: gravity compensated, 5.1) --state--> contact (J^T f expanded at x0)
                 ^ applied generalized force <--------------------+

    Input port ``u`` [N m] (the commanded torque before the FRI's g(q)); output ports
    ``state`` (q, v) [rad, rad/s]. Attributes: ``plant``, ``x0``, ``contact_force0`` (J^T f at
    x0 [N m]), ``contact_stiffness`` (d J^T f / d(q, v)). ``context_at(u)``: a context at x0
    with u fixed (for Linearize; u = -contact_force0 holds the arm at rest there)."""

    def __init__(self, station, q: np.ndarray, v: np.ndarray | None = None):
        super().__init__()
        plant, _ = _arm_plant(station)
        n = plant.num_positions()
        q = np.asarray(q, dtype=float)
        v = np.zeros(n) if v is None else np.asarray(v, dtype=float)
        self.x0 = np.concatenate([q, v])
        builder = DiagramBuilder()
        builder.AddNamedSystem("plant", plant)
        tau0, jac = contact_jacobian(station, self.x0)
        self.contact_force0, self.contact_stiffness = tau0, jac
        # J^T f(x) ~= tau0 + D (x - x0): a stateless affine block (y = D x + y0)
        contact = builder.AddNamedSystem("contact_expansion", AffineSystem(
            np.zeros((0, 0)), np.zeros((0, 2 * n)), np.zeros(0), np.zeros((n, 0)), jac,
            tau0 - jac @ self.x0))
        builder.Connect(plant.get_state_output_port(), contact.get_input_port())
        builder.Connect(contact.get_output_port(),
                        plant.get_applied_generalized_force_input_port())
        builder.ExportInput(plant.get_actuation_input_port(), "u")
        builder.ExportOutput(plant.get_state_output_port(), "state")
        builder.BuildInto(self)
        self.set_name("continuous_station")
        self.plant = plant

    def context_at(self, u: np.ndarray | None = None) -> Context:
        """A context at x0 with the input u [N m] fixed (default: -J^T f at x0, at rest)."""
        ctx = self.CreateDefaultContext()
        self.plant.SetPositionsAndVelocities(self.plant.GetMyMutableContextFromRoot(ctx),
                                             self.x0)
        u = -self.contact_force0 if u is None else np.asarray(u, dtype=float)
        self.GetInputPort("u").FixValue(ctx, u)
        return ctx


def contact_operating_point(station, theta: float, force_N: float) -> np.ndarray:
    """The planar arm's q [rad] with its tool pressed ``force_N`` [N] into the surface at
    the path point p(theta): the surface's point plus the spring's depth F / k_e (3.9)
    along the material side's normal."""
    env_config = station.scenario.environment
    path, robot = station.task.path, station.task.robot
    side = env_config.side
    depth = env_config.surface_offset + force_N / env_config.stiffness
    y = path.position(theta) + side * depth * np.asarray(path.normal(theta), dtype=float)
    return robot.inverse_kinematics(y, station.scenario.robot.elbow)
