"""The plan's velocity back-off that covers the force sensor's noise.

The NMPC's arm model holds the measured force on the arm as the torque J(q_0)^T f over the
horizon (5.2a, Remark 5.1), so the plan's q' one period on, the one the plant realizes,
counts on the measured force: with the noise w on the sample (force_sensor.noise_std,
w ~ N(0, sigma^2 I)) the plant's q'(t_k+1) differs from the plan's by

    Delta q' = M(q)^-1 J(q)^T w delta                                  ((5.1) against (5.2a))

(delta the period), whatever the plan. Each joint's Delta q'_i is Gaussian with the standard
deviation sigma_h |row_i(M^-1 J^T)| delta, sigma_h the noise left in the held torque after its
low-pass (contact_torque_filter_gain: tau += a (tau_m - tau), white noise of std sigma keeps
sigma sqrt(a / (2 - a))). The plan keeps |q'_i| inside v_bound_i by VELOCITY_BOUND_BACKOFF
plus NOISE_BACKOFF_SIGMAS of those deviations, the largest over configurations along the
path; without noise the back-off is VELOCITY_BOUND_BACKOFF alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from mpfc_drake.admittance import contact_torque_filter_gain
from mpfc_drake.ocp.constraints import VELOCITY_BOUND_BACKOFF

#: The plan's velocity bound covers this many standard deviations of the noise's one-period
#: velocity error (one-sided 3e-5 a sample and joint at the bound).
NOISE_BACKOFF_SIGMAS = 4.0
#: A back-off above this fraction of v_bound leaves too little speed to plan with: larger
#: ones are capped (the noise then counts against the run's bound check).
MAX_VELOCITY_BACKOFF = 0.5
#: Configurations along the path the velocity error is evaluated at (the start included).
BACKOFF_PATH_SAMPLES = 16


def held_noise_std(noise_std_N: float, torque_gain: float) -> float:
    """The noise's standard deviation left in the held contact torque [N] after the low-pass
    tau += a (tau_m - tau) of gain ``torque_gain`` a in (0, 1] (1: none)."""
    a = float(torque_gain)
    return float(noise_std_N) * math.sqrt(a / (2.0 - a))


def noise_velocity_error(robot, configurations: Iterable[np.ndarray], period_s: float
                         ) -> np.ndarray:
    """max over ``configurations`` of |row_i(M(q)^-1 J(q)^T)| delta, one a joint: the
    standard deviation of the one-period velocity error of 1 N of noise on each force
    component [rad/s per N]. ``robot``: mass_matrix and tool_jacobian at q."""
    worst = None
    for q in configurations:
        q = np.asarray(q, dtype=float)
        G = np.linalg.solve(robot.mass_matrix(q), np.asarray(robot.tool_jacobian(q),
                                                              dtype=float).T)
        rows = np.linalg.norm(G, axis=1) * period_s
        worst = rows if worst is None else np.maximum(worst, rows)
    if worst is None:
        raise ValueError("noise_velocity_error: needs at least one configuration")
    return worst


def velocity_backoff(robot, configurations: Iterable[np.ndarray], v_bound, period_s: float,
                     noise_std_N: float, torque_gain: float) -> tuple[float, ...]:
    """The plan's back-off inside v_bound, a fraction of each joint's bound [-]
    (module docstring); () without noise (VELOCITY_BOUND_BACKOFF for every joint)."""
    if noise_std_N <= 0.0:
        return ()
    sigma = held_noise_std(noise_std_N, torque_gain)
    error = noise_velocity_error(robot, configurations, period_s)
    backoff = VELOCITY_BOUND_BACKOFF + NOISE_BACKOFF_SIGMAS * sigma * error / np.asarray(
        v_bound, dtype=float)
    return tuple(float(b) for b in np.minimum(backoff, MAX_VELOCITY_BACKOFF))



def scenario_velocity_backoff(scenario, v_bound,
                              sampled_arm: Callable[[int], tuple[object, Iterable[np.ndarray]]]
                              ) -> tuple[float, ...]:
    """velocity_backoff of a scenario's force sensor (force_sensor.noise_std; the held
    torque's low-pass of its delay_steps, controller.period and
    controller.contact_torque_lowpass) inside ``v_bound``, one period controller.period;
    ``sampled_arm(BACKOFF_PATH_SAMPLES)``: (the robot, its configurations along the path),
    called only with noise; () without noise."""
    fs, c = scenario.force_sensor, scenario.controller
    if fs.noise_std <= 0.0:
        return ()
    robot, configurations = sampled_arm(BACKOFF_PATH_SAMPLES)
    gain = contact_torque_filter_gain(fs.delay_steps, c.period, c.contact_torque_lowpass)
    return velocity_backoff(robot, configurations, v_bound, c.period, fs.noise_std, gain)
