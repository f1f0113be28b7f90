"""Static force feasibility: can the torque bounds press the desired force along the path?

Before a contact run is worth having, check that the commanded torque can hold the desired
force at all: pressing F_d along d(theta) at rest needs the joint torque

    u(theta) = J(q(theta))^T (F_d d(theta))                        (the -J^T F term of 5.2a)

(the FRI adds g(q), so gravity is not part of u; see systems/fri.py). The check samples the
*whole* parameter range [theta_min, theta_max] (not only the part reachable within the run's
duration: the NMPC may drive the path to its end, and the whole range is the conservative
choice) and compares |u_i| with controller.u_bound[i].

q(theta) is the inverse kinematics (robot.elbow branch) of the point where the tool sits in
steady contact, p(theta) + d(theta) gamma_ss with gamma_ss = F_d / k_e (the penetration of a
linear surface on the path; clipped to admittance.gamma_bounds). Surface offsets and the ball's
radius variation (millimetres) are ignored: they move q, and so u, by a negligible amount.
If that point is out of reach the path point p(theta) itself is used.

Meaningful only with contact (environment.kind != none) and a force law
(admittance.kind != none or controller.kind == impedance); otherwise the report is ok.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import ConfigError, Scenario
from mpfc_drake.paths import Path
from mpfc_drake.robot import RobotModel

log = logging.getLogger(__name__)


def torque_ratio(J, f, u_bound, contact_torque: list[float] | None = None) -> float:
    """max_i |(J^T f)_i| / u_bound_i: the contact torque of the force ``f`` [N] on the tool
    (the -J^T F term of 5.2a) against the torque bounds [N m] (J: m rows of n, nested lists
    of Python floats or an array; ``contact_torque``: J^T f when the caller has it)."""
    if contact_torque is not None:
        tau = contact_torque
    elif not isinstance(J, list):
        tau = (np.asarray(J).T @ np.asarray(f, dtype=float)).tolist()
    elif len(f) == 2:  # the planar arm: the products written out (cheaper)
        f1, f2 = f
        tau = [a * f1 + b * f2 for a, b in zip(*J, strict=True)]
    else:
        tau = [sum(a * b for a, b in zip(column, f, strict=True))
               for column in zip(*J, strict=True)]
    return max([abs(t) / b for t, b in zip(tau, u_bound, strict=True)])


#: RK4's stability limit on the negative real axis: |lambda h| [1] (its stability polynomial
#: 1 + z + z^2/2 + z^3/6 + z^4/24 reaches -1 at z = -2.785).
RK4_REAL_AXIS_LIMIT = 2.785


def check_friction_step(robot, q0, friction, step_s: float) -> None:
    """Refuse joint friction that the controller model's RK4 step (the OCP's period /
    controller.integrator_substeps, ``step_s`` [s]) cannot integrate: the damping rate of
    the friction at rest, the largest eigenvalue of M(q0)^-1 dtau_F/dq' (5.1; viscous plus
    Coulomb / smoothing velocity), times the step beyond RK4's stability limit makes the
    predicted joint velocity grow where it should decay (a light wrist joint is the first to
    go). ``friction``: the model's (task.model_friction), None: nothing to check."""
    if friction is None:
        return
    M = robot.mass_matrix(np.asarray(q0, dtype=float))
    slope = friction.derivative(np.zeros(len(friction.viscous)))
    rate = float(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(slope))).real))
    if rate * step_s > RK4_REAL_AXIS_LIMIT:
        key = "robot.friction_coulomb" if np.any(friction.coulomb) else "robot.friction_viscous"
        raise ConfigError(
            f"{key}: the controller model's friction damps the arm at {rate:.4g} 1/s at the "
            f"start, beyond what its RK4 step of {step_s:g} s integrates (needs <= "
            f"{RK4_REAL_AXIS_LIMIT / step_s:.4g} 1/s): smaller friction on the light joints, "
            "more controller.integrator_substeps, or a smaller robot.model_friction_scale")


def check_start_contact(environment, q0, u_bound) -> None:
    """Refuse a start at rest whose contact force the torque bounds cannot hold: the surface
    would throw the arm off faster than any controller within |u| <= u_bound could brake it
    (its stored energy exceeds what the bounded torque can take out over the penetration).
    ``environment``: a block with evaluate(q, v, t) -> (y, J, f_on_tool, delta)."""
    q0 = np.asarray(q0, dtype=float)
    _, J, f, delta = environment.evaluate(q0, np.zeros_like(q0), 0.0)
    ratio = torque_ratio(J, f, u_bound)
    if ratio > 1.0:
        force = float(np.linalg.norm(f))
        raise ConfigError(
            f"environment.surface_offset: the start at rest is {1e3 * delta:.2f} mm inside "
            f"the surface and pressed with {force:.1f} N, {ratio:.2f} times what "
            f"controller.u_bound {list(u_bound)} N m can hold; allowed: a start whose contact "
            f"force the torque bounds can hold (here at most {force / ratio:.1f} N)")


#: With a delayed force, the tool's contact mode sqrt(k_e / m) (m: the arm's mass along the
#: force direction) is held only up to this many times the sampling's Nyquist frequency
#: pi / delta. Measured on circle_force (m = 2.2 kg at the start, 3 ms, 4 s runs): 3e6 N/m
#: (1166 rad/s, 1.11 x) holds 10 N at delays 3 and 10; 5e6 N/m (1505 rad/s, 1.44 x) bounces
#: (+-11 N) at 3 and loses the contact at 10; 1e7 N/m (2129 rad/s, 2.03 x) loses it at every
#: delay from 1 on, and holds it without a delay.
CONTACT_MODE_NYQUIST_RATIO = 1.25
#: The same limit on the seven-joint arm (m = 2.35 kg along the table's normal at the start of
#: lwr7_table_binormal), lower: in the 2.6 s runs of the seed-0 campaign
#: (benchmarks/campaign_seed0.csv) none of the 10 delayed runs at 0.58-1.14 times the Nyquist
#: frequency (delays 4-10) held F_d over the last second (8 at 0 N: the table lost for good),
#: and 8 of them passed the wrist's velocity limit; all 10 at 0.2-0.54 x (delays 1-10) held it.
SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO = 0.55
#: ... and without a sensor delay (the loop's own period): on lwr7_table_binormal's table
#: (F_d = 7 N, 2.6 s), 0.58 x (8.7e5 N/m) held F_d (36 % ripple over the last second), 0.65 x
#: (1.09e6 N/m) lost it (0.86 N over the last second) with the wrist at 1.31 times its limit.
SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO = 0.6


def contact_stiffness_bound(environment, desired_force_N: float) -> float:
    """The largest local stiffness [N/m] the environment presents near F_d: the schedule's
    largest entry, the sinusoid's peak, the ball's table, Hunt-Crossley's slope at F_d."""
    k = max([environment.stiffness, *(k for _, k in environment.stiffness_schedule)])
    if environment.kind == "ball":
        table = np.asarray(environment.stiffness_table, dtype=float)
        k *= float(table.max() / table[0])
    if environment.kind == "hunt_crossley":
        n = environment.hunt_crossley_exponent
        depth = (max(desired_force_N, 1e-3) / k) ** (1.0 / n)
        k = n * k * depth ** (n - 1.0)  # d f / d delta of (3.24) at F_d
    return k + environment.stiffness_amplitude


def check_delayed_contact(environment, delay_steps: int, period_s: float, robot, q0,
                          direction, desired_force_N: float,
                          nyquist_ratio: float = CONTACT_MODE_NYQUIST_RATIO,
                          undelayed_ratio: float | None = None) -> None:
    """Refuse a delayed force on a surface whose contact mode the sampled loop cannot hold
    (``nyquist_ratio``: CONTACT_MODE_NYQUIST_RATIO for the planar arm,
    SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO for the seven-joint one): the tool bounces off it
    for good. ``undelayed_ratio``: the limit without a sensor delay (the sampled loop's own
    period of delay; SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO), None: no limit.
    ``robot``: mass_matrix and tool_jacobian at q; ``direction``: the force direction d at
    the start."""
    if delay_steps < 1:
        if undelayed_ratio is None:
            return
        nyquist_ratio = undelayed_ratio
    if environment.kind in ("none", "drake_point"):
        return
    q0 = np.asarray(q0, dtype=float)
    J = np.asarray(robot.tool_jacobian(q0), dtype=float)
    d = np.asarray(direction, dtype=float)
    w = J.T @ d
    mass = 1.0 / float(w @ np.linalg.solve(robot.mass_matrix(q0), w))  # m along d [kg]
    k = contact_stiffness_bound(environment, desired_force_N)
    mode = math.sqrt(k / mass)
    limit = nyquist_ratio * math.pi / period_s
    if mode > limit:
        raise ConfigError(
            f"environment.stiffness: {k:.3g} N/m with force_sensor.delay_steps {delay_steps}: "
            f"the tool's contact mode sqrt(k_e / m) = {mode:.0f} rad/s (m = {mass:.2f} kg, the "
            f"arm's mass along the force) is beyond {nyquist_ratio} times the "
            f"sampling's Nyquist frequency ({limit:.0f} rad/s at controller.period "
            f"{period_s} s): with the force a period late or more the tool bounces off it "
            f"for good; allowed: "
            f"k_e <= {limit ** 2 * mass:.3g} N/m at this period"
            + (", or no delay" if delay_steps >= 1 and (
                undelayed_ratio is None or mode <= undelayed_ratio * math.pi / period_s)
               else ""))


class ForceFeasibilityWarning(UserWarning):
    """The torque bounds cannot hold the desired force somewhere on the path."""


@dataclass
class FeasibilityReport:
    """Result of :func:`force_feasibility`.

    worst_theta: path parameter with the largest torque-to-bound ratio (None if not checked).
    worst_torque_ratio: max_i |u_i| / u_bound_i there (<= 1: feasible).
    max_force_N: the largest force along d that the bounds allow at the worst point [N]
    (F_d / worst_torque_ratio; inf when no torque is needed).
    max_torque_Nm: largest |u_2|, |u_4| over the path [N m] (each joint's own maximum).
    """

    ok: bool
    worst_theta: float | None
    worst_torque_ratio: float
    max_force_N: float
    message: str
    max_torque_Nm: tuple[float, float] = (0.0, 0.0)


def _applies(scenario: Scenario) -> bool:
    force_law = scenario.admittance.kind != "none" or scenario.controller.kind == "impedance"
    return force_law and scenario.environment.kind != "none"


def static_torques(scenario: Scenario, robot: RobotModel, path: Path,
                   direction: ForceDirection, samples: int = 400):
    """(theta (K,), u (K, 2)): the static torque J^T (F_d d) along the path."""
    F_d = scenario.admittance.desired_force
    lo, hi = scenario.admittance.gamma_bounds
    gamma_ss = float(np.clip(F_d / scenario.environment.stiffness, lo, hi))
    thetas = np.linspace(path.theta_min, path.theta_max, samples)
    u = np.empty((samples, 2))
    for i, theta in enumerate(thetas):
        d = direction(theta)
        try:
            q = robot.inverse_kinematics(direction.updated_path(theta, gamma_ss),
                                         scenario.robot.elbow)
        except ConfigError:
            q = robot.inverse_kinematics(path.position(theta), scenario.robot.elbow)
        u[i] = robot.tool_jacobian(q).T @ (F_d * d)
    return thetas, u


def force_feasibility(scenario: Scenario, robot: RobotModel, path: Path,
                      direction: ForceDirection, samples: int = 400,
                      warn: bool = True) -> FeasibilityReport:
    """Check that controller.u_bound can press admittance.desired_force along ``direction``
    everywhere on the path (see the module docstring); warn (ForceFeasibilityWarning) if not."""
    F_d = float(scenario.admittance.desired_force)
    if not _applies(scenario):
        return FeasibilityReport(True, None, 0.0, float("inf"),
                                 "no contact force requested: nothing to check")
    u_bound = np.asarray(scenario.controller.u_bound, dtype=float)
    try:
        thetas, u = static_torques(scenario, robot, path, direction, samples)
    except ConfigError as e:
        msg = f"force feasibility: cannot evaluate the path ({e})"
        if warn:
            warnings.warn(msg, ForceFeasibilityWarning, stacklevel=2)
        return FeasibilityReport(False, None, float("inf"), 0.0, msg)
    ratio = np.max(np.abs(u) / u_bound, axis=1)
    k = int(np.argmax(ratio))
    worst = float(ratio[k])
    max_force = abs(F_d) / worst if worst > 0 else float("inf")
    max_u = tuple(float(x) for x in np.max(np.abs(u), axis=0))
    ok = worst <= 1.0
    text = (f"{abs(F_d):g} N along {direction.kind} needs up to |u| = "
            f"[{max_u[0]:.2f}, {max_u[1]:.2f}] N m (bounds {u_bound.tolist()}); worst at "
            f"theta = {thetas[k]:.3f} (u = {np.round(u[k], 2).tolist()}, "
            f"{worst:.2f} x bound), where at most {max_force:.2f} N is possible")
    msg = ("force feasible: " if ok else "force NOT feasible: ") + text
    if not ok:
        log.warning(msg)
        if warn:
            warnings.warn(msg, ForceFeasibilityWarning, stacklevel=2)
    return FeasibilityReport(ok, float(thetas[k]), worst, max_force, msg, max_u)


def scenario_feasibility(scenario: Scenario, warn: bool = True) -> FeasibilityReport:
    """:func:`force_feasibility` for a scenario, building its robot, path and direction."""
    from mpfc_drake.task import make_task

    task = make_task(scenario)
    return force_feasibility(scenario, task.robot_model, task.path, task.direction, warn=warn)
