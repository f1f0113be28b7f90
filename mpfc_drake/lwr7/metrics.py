"""The figures of merit of a seven-joint run, from its log (lwr7/simulate.py).

- path error: ||y - p~(theta, gamma)|| [m] after 0.2 s, p~ = p + d(theta) gamma (4.39) (d
  of lwr7/direction.py, into the surface), theta and gamma the controller's (its
  ``reference``); for a controller without a timing law (no theta): the distance to the
  path's nearest point (2.28) instead (``path_error_reference`` says which).
- force: F_n = f_contact . N(y), the force on the tool along the surface's outward normal at
  the tool [N]; its error against F_d over the last second [%] (the largest and the mean),
  and the angle of f_contact to N [deg] (lwr7.plots.force_angle_to_normal_deg).
- joint limits: the worst ratio over the run and the joints of |q - mid| / half-range, |q'| /
  q'_max, |u + g(q)| / tau_max (the joint's whole torque, the FRI's g(q) included) and |u| /
  tau_max (the commanded torque); <= 1 holds the limit.
- the controller: solver failures, fallbacks, the update's and the feedback's wall times
  (median and 99th percentile) [s], from its ``diagnostics`` (None without one).
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.config.lwr7 import Lwr7Scenario
from mpfc_drake.lwr7.direction import force_direction
from mpfc_drake.lwr7.plots import force_angle_to_normal_deg
from mpfc_drake.lwr7.task import Lwr7Task
from mpfc_drake.metrics import force_is_asked, gamma_at_bound, path_error, run_status

PATH_ERROR_AFTER_S = 0.2
FORCE_WINDOW_S = 1.0
#: |f| below this counts as no contact for the angle [N].
CONTACT_THRESHOLD_N = 0.1


def path_errors(log: dict, task: Lwr7Task, scenario: Lwr7Scenario) -> tuple[np.ndarray, str]:
    """(error [m] per row, what it is measured against)."""
    y, theta = log["y"], log.get("theta")
    if theta is not None and np.all(np.isfinite(theta)):
        gamma = np.nan_to_num(log.get("gamma", np.zeros_like(theta)))
        return (path_error({"y": y, "theta": theta, "gamma": gamma},
                           force_direction(scenario, task.path)),
                "p~(theta, gamma) of the controller (4.39)")
    nearest = np.array([task.path.nearest(p) for p in y])
    return (np.linalg.norm(y - task.path.position(nearest), axis=1),
            "the nearest point of p (2.28): no timing law")


def normal_force(log: dict, task: Lwr7Task) -> np.ndarray:
    """F_n [N] per row: the force on the tool along the surface's outward normal at y."""
    if task.surface is None:
        return np.zeros(len(log["t"]))
    N = np.broadcast_to(task.surface.outward_normal(log["y"]), log["y"].shape)
    return np.einsum("ij,ij->i", log["f_contact"], N)


def limit_ratios(log: dict, task: Lwr7Task) -> dict[str, np.ndarray]:
    """Per row, the worst joint's ratio to its limit (module docstring): ``position``,
    ``velocity`` and, with a logged u, ``torque`` (u + g(q))."""
    limits = task.robot.limits
    mid = 0.5 * (limits.upper_rad + limits.lower_rad)
    half = 0.5 * (limits.upper_rad - limits.lower_rad)
    out = {"position": np.max(np.abs(log["q"] - mid) / half, axis=1),
           "velocity": np.max(np.abs(log["v"]) / limits.velocity_rad_per_s, axis=1)}
    u = log.get("u")
    if u is not None and np.all(np.isfinite(u)):
        g = np.array([task.robot.gravity(q) for q in log["q"]])
        out["torque"] = np.max(np.abs(u + g) / limits.effort_N_m, axis=1)
    return out


def _ratio(values: np.ndarray, bound: np.ndarray) -> tuple[float, int]:
    """(the largest |values| / bound over rows and joints, its joint 1..n)."""
    r = np.max(np.abs(values) / bound, axis=0)
    return float(r.max()), int(np.argmax(r)) + 1


def _stat(x: np.ndarray | None, q: float | None = None) -> float | None:
    if x is None or not np.all(np.isfinite(x)) or not len(x):
        return None
    return float(np.median(x) if q is None else np.percentile(x, q))


def summarize_lwr7(log: dict, scenario: Lwr7Scenario, task: Lwr7Task,
                   controller: str = "") -> dict:
    """The metrics of the module docstring as summary.json's dict (``controller``: the
    controller block's name for the record)."""
    t = log["t"]
    limits = task.robot.limits
    a = scenario.admittance
    err, reference = path_errors(log, task, scenario)
    after = t >= PATH_ERROR_AFTER_S
    last = t >= t[-1] - FORCE_WINDOW_S
    fn = normal_force(log, task)
    pressing = a.kind != "none"
    force_err = 100.0 * np.abs(fn - a.desired_force) / a.desired_force if pressing else None
    angle = force_angle_to_normal_deg(log["y"], log["f_contact"], task.surface,
                                      CONTACT_THRESHOLD_N)
    contact = np.isfinite(angle)
    mid = 0.5 * (limits.upper_rad + limits.lower_rad)
    half = 0.5 * (limits.upper_rad - limits.lower_rad)
    q_ratio, q_joint = _ratio(log["q"] - mid, half)
    v_ratio, v_joint = _ratio(log["v"], limits.velocity_rad_per_s)
    u = log.get("u")
    has_u = u is not None and np.all(np.isfinite(u))
    if has_u:
        g = np.array([task.robot.gravity(q) for q in log["q"]])
        tau_ratio, tau_joint = _ratio(u + g, limits.effort_N_m)
        u_ratio, u_joint = _ratio(u, limits.effort_N_m)
    ok = log.get("solver_ok")
    monitored = ok is not None and len(ok) and np.all(np.isfinite(ok))
    theta = log.get("theta")
    timed = theta is not None and np.all(np.isfinite(theta)) and len(theta)
    span = scenario.path.theta_max - scenario.path.theta_min
    fallbacks = int(log["fallback_count"][-1]) if monitored else None
    sensor_faults = (int(log["sensor_fault_count"][-1])
                     if monitored and "sensor_fault_count" in log else 0)
    mean_last_second = float(fn[last].mean())
    progress = float((theta[-1] - scenario.path.theta_min) / span) if timed else None
    status, reasons = run_status(
        bool(monitored), float(t[-1] - t[0]), fallbacks or 0, sensor_faults,
        {"|q|": q_ratio, "|q'|": v_ratio, "|u + g(q)|": tau_ratio if has_u else None},
        a.desired_force if (pressing and task.surface is not None and force_is_asked(scenario))
        else None,
        mean_last_second, progress, scenario.controller.theta_dot_bounds[1], span,
        gamma_at_bound(log["gamma"][last], *a.gamma_bounds) if "gamma" in log else False)
    return {
        "scenario": scenario.name,
        "arm": scenario.arm,
        "controller": controller or scenario.controller.kind,
        "solver": scenario.controller.solver,
        "duration_s": float(t[-1] - t[0]),
        "steps": int(len(t)),
        "start_q_rad": np.round(task.q0, 6).tolist(),
        "path_error_reference": reference,
        "max_path_error_after_0.2s_m": float(err[after].max()) if after.any() else None,
        "mean_path_error_after_0.2s_m": float(err[after].mean()) if after.any() else None,
        "desired_force_N": a.desired_force if pressing else 0.0,
        "mean_normal_force_last_second_N": mean_last_second,
        "max_force_error_last_second_percent": float(force_err[last].max()) if pressing
        else None,
        "mean_force_error_last_second_percent": float(
            100.0 * abs(fn[last].mean() - a.desired_force) / a.desired_force) if pressing
        else None,
        "max_force_angle_last_second_deg": float(np.max(angle[last & contact]))
        if np.any(last & contact) else None,
        "max_force_angle_in_contact_deg": float(np.max(angle[contact & after]))
        if np.any(contact & after) else None,
        "solver_failures": int(np.sum(ok < 0.5)) if monitored else None,
        "fallbacks": fallbacks,
        "sensor_faults": sensor_faults if monitored else None,
        # the planar summary's rule (metrics.run_status): ok, the run did what was asked;
        # degraded: ``reasons`` says why; None: a controller without diagnostics
        "status": status,
        "reasons": reasons,
        "joint_position_ratio_max": q_ratio, "joint_position_ratio_joint": q_joint,
        "joint_velocity_ratio_max": v_ratio, "joint_velocity_ratio_joint": v_joint,
        "joint_torque_ratio_max": tau_ratio if has_u else None,
        "joint_torque_ratio_joint": tau_joint if has_u else None,
        "commanded_torque_ratio_max": u_ratio if has_u else None,
        "commanded_torque_ratio_joint": u_joint if has_u else None,
        "joint_limits_held": bool(q_ratio <= 1.0 and v_ratio <= 1.0
                                  and (not has_u or tau_ratio <= 1.0)),
        "update_time_median_s": _stat(log.get("solve_time")),
        "update_time_p99_s": _stat(log.get("solve_time"), 99),
        "feedback_time_median_s": _stat(log.get("feedback_time")),
        "feedback_time_p99_s": _stat(log.get("feedback_time"), 99),
        "path_progress": progress,
        "theta_end": float(theta[-1]) if timed else None,
    }
