"""Figures of merit of a run, computed from its log (one row per controller period)."""

from __future__ import annotations

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import Scenario
from mpfc_drake.ocp.solution import QP_PATHS


def path_error(log: dict, direction: ForceDirection) -> np.ndarray:
    """||y - p~(theta, gamma)|| [m] per row: the error against the updated path (4.41e);
    equal to ||y - p(theta)|| when gamma = 0 (2.26)."""
    return np.linalg.norm(log["y"] - direction.updated_path(log["theta"], log["gamma"]), axis=1)


def exerted_force(log: dict, direction: ForceDirection, key: str = "f_contact") -> np.ndarray:
    """Force the tool exerts on the environment along the force direction [N] per row (4.23)."""
    d = direction(log["theta"])
    return -np.sum(d * log[key], axis=1)


SATURATION_RTOL = 1e-3
"""A torque counts as saturated within this fraction of its bound: |u_i| >= (1 - tol) u_max,i."""


def saturated_samples(u: np.ndarray, u_bound) -> np.ndarray:
    """Per row: True where some |u_i| is at its bound (within SATURATION_RTOL). The one
    definition for every controller kind (NMPC, impedance), applied to the logged u."""
    ub = np.asarray(u_bound, dtype=float)
    return np.any(np.abs(np.asarray(u)) >= (1.0 - SATURATION_RTOL) * ub, axis=-1)


#: The force goal: the mean exerted force over the last second within this fraction of F_d
#: (and at least FORCE_BAND_N), judged on runs of at least GOAL_MIN_DURATION_S.
FORCE_BAND_FRACTION = 0.05
FORCE_BAND_N = 0.2
#: The path goal: at least this share of the progress the timing law's speed bound allows in
#: the run's duration (theta'_max (T - PROGRESS_START_S), up to the path's end).
PROGRESS_FRACTION = 0.5
PROGRESS_START_S = 0.5
#: Runs shorter than this [s] are judged on their bounds and the controller's health only.
GOAL_MIN_DURATION_S = 1.5


def run_status(monitored: bool, duration_s: float, fallbacks: int, sensor_faults: int,
               bound_ratios: dict[str, float], desired_force_N: float | None,
               mean_force_last_second_N: float, path_progress: float | None,
               speed_bound: float | None, path_span: float,
               gamma_at_bound: bool = False) -> tuple[str | None, list[str]]:
    """(status, reasons) of a run, the same rule for every arm: ``ok`` only when it did what
    was asked, else ``degraded`` with one reason a goal it missed.

    - the controller's health: no sample on the NMPC's fallback, none on a held force;
    - the bounds: every ratio of ``bound_ratios`` (name -> the run's worst |x| / bound) <= 1;
    - the force (``desired_force_N`` given: a force is asked): the mean over the last
      second within FORCE_BAND_FRACTION of F_d (at least FORCE_BAND_N);
    - the path: ``path_progress`` at least PROGRESS_FRACTION of what ``speed_bound`` (the
      timing law's theta'_max [1/s]) allows over a path of ``path_span`` (theta_f - theta_0).
    ``gamma_at_bound``: the admittance's gamma sat at one of its bounds over the last second
    (a missed force then says that the surface is out of its reach).
    The force and path goals are judged on runs of GOAL_MIN_DURATION_S or more. ``monitored``
    False (a controller without diagnostics): status None and no reasons."""
    if not monitored:
        return None, []
    reasons = []
    if fallbacks:
        reasons.append(f"{fallbacks} samples on the NMPC's fallback (failed solves)")
    if sensor_faults:
        reasons.append(f"{sensor_faults} samples of a measured force the arm's motion showed "
                       f"wrong (a sensor fault: the last plausible force held)")
    for name, ratio in bound_ratios.items():
        if ratio is not None and not ratio <= 1.0:
            reasons.append(f"{name} reached {ratio:.3f} times its bound")
    if duration_s >= GOAL_MIN_DURATION_S:
        if desired_force_N is not None:
            band = max(FORCE_BAND_FRACTION * desired_force_N, FORCE_BAND_N)
            if not abs(mean_force_last_second_N - desired_force_N) <= band:
                reasons.append(f"mean force over the last second {mean_force_last_second_N:.3g}"
                               f" N, outside {desired_force_N:.3g} +- {band:.2g} N")
                if gamma_at_bound:
                    reasons.append("gamma at its bound over the last second: the force is out "
                                   "of reach within admittance.gamma_bounds (a surface too "
                                   "soft or too far)")
        if path_progress is not None and speed_bound is not None and path_span > 0.0:
            expected = min(1.0, speed_bound * max(duration_s - PROGRESS_START_S, 0.0)
                           / path_span)
            if not path_progress >= PROGRESS_FRACTION * expected:
                reasons.append(f"path progress {path_progress:.3f}, below "
                               f"{PROGRESS_FRACTION:g} x the {expected:.3f} its speed bound "
                               f"allows")
    return ("degraded" if reasons else "ok"), reasons


def gamma_at_bound(gamma: np.ndarray, lower_m: float, upper_m: float) -> bool:
    """Whether gamma [m] sat at one of its bounds at every row given (to 1e-9 m)."""
    g = np.asarray(gamma, dtype=float)
    return bool(len(g) and np.all(np.isfinite(g))
                and (np.all(g >= upper_m - 1e-9) or np.all(g <= lower_m + 1e-9)))


def force_is_asked(scenario) -> bool:
    """Whether the run has a force goal: a surface, and a force law that presses."""
    return (scenario.environment.kind != "none" and scenario.admittance.kind != "none"
            and (scenario.admittance.desired_force > 0.0))


#: The numeric metrics of summarize() plus those simulate() adds (a test keeps them in step):
#: what ``mpfc-drake sweep --metric`` may plot.
NUMERIC_METRICS = (
    "duration_s", "steps", "mean_path_error_after_0.1s_m", "max_path_error_after_0.1s_m",
    "desired_force_N", "mean_force_last_quarter_N", "mean_force_last_second_N",
    "std_force_last_quarter_N", "min_force_after_0.5s_N", "max_force_after_0.5s_N",
    "path_progress", "theta_start", "theta_end", "theta_dot_min", "theta_dot_max",
    "max_abs_q_over_bound", "max_abs_v_over_bound", "max_abs_u_over_bound",
    "solve_time_median_s", "solve_time_p99_s", "solve_time_max_s", "solver_failures",
    "torque_saturations", "fallbacks", "sensor_faults", "qp_library_solves", "wall_time_s",
    "real_time_factor",
)


def summarize(log: dict, scenario: Scenario, direction: ForceDirection) -> dict:
    """Metrics of a run: path error, force, bounds, solver statistics."""
    c = scenario.controller
    t = log["t"]
    err = path_error(log, direction)
    theta_0, theta_f = scenario.path.parameter_range()
    # Table 5.1's window: after the 0.1 s start-up, until theta reaches theta_f (the
    # traversal; at rest at the path end the error is that of a regulator, not a follower).
    after = (t > 0.1) & (log["theta"] < theta_f - 1e-6)
    settled = t >= 0.5
    force = exerted_force(log, direction)
    last_quarter = t >= t[-1] - 0.25 * (t[-1] - t[0])
    last_second = t >= t[-1] - 1.0
    solve = log["solve_time"]
    monitored = bool(np.all(np.isfinite(log["solver_ok"])))
    qb, vb, ub = (np.asarray(c.q_bound), np.asarray(c.v_bound), np.asarray(c.u_bound))
    ratios = {"|q|": float(np.max(np.abs(log["q"]) / qb)),
              "|q'|": float(np.max(np.abs(log["v"]) / vb)),
              "|u|": float(np.max(np.abs(log["u"]) / ub))}
    fallbacks = (int(log["fallback_count"][-1]) if len(t) else 0) if monitored else None
    sensor_faults = (int(log["sensor_fault_count"][-1])
                     if monitored and "sensor_fault_count" in log and len(t) else 0)
    progress = float((log["theta"][-1] - theta_0) / (theta_f - theta_0))
    mean_last_second = float(np.mean(force[last_second]))
    speed = (c.theta_dot_bounds[1] if c.kind != "impedance" else c.path_speed)
    lo, hi = scenario.admittance.gamma_bounds
    gamma_last = log["gamma"][last_second]
    status, reasons = run_status(
        monitored, float(t[-1] - t[0]), fallbacks or 0, sensor_faults, ratios,
        scenario.admittance.desired_force if force_is_asked(scenario) else None,
        mean_last_second, progress if np.isfinite(progress) else None, speed,
        theta_f - theta_0, gamma_at_bound(gamma_last, lo, hi))
    return {
        "scenario": scenario.name,
        "controller": c.kind,
        "solver": c.solver if c.kind == "nmpc" else "none",
        "duration_s": float(t[-1] - t[0]),
        "steps": int(len(t)),
        "mean_path_error_after_0.1s_m": float(np.mean(err[after])) if after.any() else None,
        "max_path_error_after_0.1s_m": float(np.max(err[after])) if after.any() else None,
        "desired_force_N": scenario.admittance.desired_force,
        "mean_force_last_quarter_N": float(np.mean(force[last_quarter])),
        "mean_force_last_second_N": mean_last_second,
        "std_force_last_quarter_N": float(np.std(force[last_quarter])),
        "min_force_after_0.5s_N": float(np.min(force[settled])) if settled.any() else None,
        "max_force_after_0.5s_N": float(np.max(force[settled])) if settled.any() else None,
        "path_error_window": "t > 0.1 s and theta < theta_f",
        # Share of the path traversed: 1 once theta reaches theta_f.
        "path_progress": progress,
        "theta_start": float(log["theta"][0]),
        "theta_end": float(log["theta"][-1]),
        "theta_dot_min": float(np.min(log["theta_dot"])),
        "theta_dot_max": float(np.max(log["theta_dot"])),
        "max_abs_q_over_bound": ratios["|q|"],
        "max_abs_v_over_bound": ratios["|q'|"],
        "max_abs_u_over_bound": ratios["|u|"],
        "solve_time_median_s": float(np.median(solve)),
        "solve_time_p99_s": float(np.percentile(solve, 99)),
        "solve_time_max_s": float(np.max(solve)),
        "solver_failures": int(np.sum(log["solver_ok"] < 0.5)) if monitored else None,
        # ok: the run did what was asked (run_status); degraded: ``reasons`` says why; None:
        # a script's own controller without the diagnostics port.
        "status": status,
        "reasons": reasons,
        "fallbacks": fallbacks,
        "sensor_faults": sensor_faults if monitored else None,
        "torque_saturations": int(np.sum(saturated_samples(log["u"], ub))),
        # rti: samples whose QP needed the library solver (not the KKT-certified active set)
        "qp_library_solves": int(np.sum(log["qp_path"] == QP_PATHS.index("library"))),
    }
