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


#: The numeric metrics of summarize() plus those simulate() adds (a test keeps them in step):
#: what ``mpfc-drake sweep --metric`` may plot.
NUMERIC_METRICS = (
    "duration_s", "steps", "mean_path_error_after_0.1s_m", "max_path_error_after_0.1s_m",
    "desired_force_N", "mean_force_last_quarter_N", "mean_force_last_second_N",
    "std_force_last_quarter_N", "min_force_after_0.5s_N", "max_force_after_0.5s_N",
    "path_progress", "theta_start", "theta_end", "theta_dot_min", "theta_dot_max",
    "max_abs_q_over_bound", "max_abs_v_over_bound", "max_abs_u_over_bound",
    "solve_time_median_s", "solve_time_p99_s", "solve_time_max_s", "solver_failures",
    "torque_saturations", "fallbacks", "qp_library_solves", "wall_time_s", "real_time_factor",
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
        "mean_force_last_second_N": float(np.mean(force[last_second])),
        "std_force_last_quarter_N": float(np.std(force[last_quarter])),
        "min_force_after_0.5s_N": float(np.min(force[settled])) if settled.any() else None,
        "max_force_after_0.5s_N": float(np.max(force[settled])) if settled.any() else None,
        "path_error_window": "t > 0.1 s and theta < theta_f",
        # Share of the path traversed: 1 once theta reaches theta_f.
        "path_progress": float((log["theta"][-1] - theta_0) / (theta_f - theta_0)),
        "theta_start": float(log["theta"][0]),
        "theta_end": float(log["theta"][-1]),
        "theta_dot_min": float(np.min(log["theta_dot"])),
        "theta_dot_max": float(np.max(log["theta_dot"])),
        "max_abs_q_over_bound": float(np.max(np.abs(log["q"]) / qb)),
        "max_abs_v_over_bound": float(np.max(np.abs(log["v"]) / vb)),
        "max_abs_u_over_bound": float(np.max(np.abs(log["u"]) / ub)),
        "solve_time_median_s": float(np.median(solve)),
        "solve_time_p99_s": float(np.percentile(solve, 99)),
        "solve_time_max_s": float(np.max(solve)),
        "solver_failures": int(np.sum(log["solver_ok"] < 0.5)) if monitored else None,
        # ok: every sample's solve succeeded; degraded: some samples ran on the fallback;
        # None: a script's own controller without the diagnostics port.
        "status": ("ok" if np.all(log["solver_ok"] > 0.5) else "degraded") if monitored
        else None,
        "fallbacks": (int(log["fallback_count"][-1]) if len(t) else 0) if monitored else None,
        "torque_saturations": int(np.sum(saturated_samples(log["u"], ub))),
        # rti: samples whose QP needed the library solver (not the KKT-certified active set)
        "qp_library_solves": int(np.sum(log["qp_path"] == QP_PATHS.index("library"))),
    }
