"""The NMPC block's own settings, beside the OCP's (ocp/problem.py's OcpSettings): which
solver runs the OCP, the force sensor's delay and its compensation (Sec. 2.3.2), the held
contact torque's low-pass (5.2a, mpfc_drake.admittance), the estimated velocity's lag
compensation (Sec. 5.2.1) and theta_0, read by one function from a scenario of either arm."""

from __future__ import annotations

from dataclasses import dataclass

from mpfc_drake.admittance import contact_torque_filter_gain
from mpfc_drake.config.schema import Scenario


@dataclass(frozen=True)
class NmpcSettings:
    """What NmpcController needs besides its OCP (the defaults: its constructor's)."""

    solver: str = "snopt"
    """snopt | ipopt | rti (controller.solver)."""
    max_iterations: int = 100
    """SNOPT / IPOPT iteration limit per update (controller.max_iterations)."""
    qp_solver: str = "clarabel"
    """The real-time iteration's QP solver: clarabel | osqp (controller.qp_solver)."""
    delay_steps: int = 0
    """The force sensor's delay [periods] (force_sensor.delay_steps)."""
    delay_compensation: bool = False
    """Forward over the delay (Sec. 2.3.2; controller.delay_compensation)."""
    delay_method: str = "force_shift"
    """force_shift | forward_simulation (controller.delay_compensation_method)."""
    assumed_stiffness: float | None = None
    """k^_e [N/m] of the delay compensation and the anti-windup; None: none."""
    contact_torque_gain: float = 1.0
    """Gain a of the held contact torque's low-pass, once a period
    (admittance.contact_torque_filter_gain); 1: none."""
    velocity_lag_compensation: bool = False
    """Take the difference quotient's half-period lag out with the model (Sec. 5.2.1)."""
    initial_theta: float = 0.0
    """theta_0 of the default context [1]."""
    solver_failure_windows: tuple[tuple[float, float], ...] = ()
    """[(start, end), ...] [s] in which every solve fails (the solver_failure faults)."""


def nmpc_settings(scenario: Scenario, initial_theta: float = 0.0
                  ) -> NmpcSettings:
    """The block's settings of a scenario of either arm; ``initial_theta``: theta_0."""
    c, delay = scenario.controller, scenario.force_sensor.delay_steps
    return NmpcSettings(
        solver=c.solver, max_iterations=c.max_iterations, qp_solver=c.qp_solver,
        delay_steps=delay, delay_compensation=c.delay_compensation,
        delay_method=c.delay_compensation_method,
        assumed_stiffness=scenario.assumed_stiffness,
        contact_torque_gain=contact_torque_filter_gain(delay, c.period,
                                                       c.contact_torque_lowpass),
        velocity_lag_compensation=(scenario.velocity_estimator.enabled
                                   and c.velocity_lag_compensation),
        initial_theta=initial_theta,
        solver_failure_windows=tuple(scenario.fault_windows("solver_failure")))
