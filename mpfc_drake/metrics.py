"""Figures of merit of a run of either arm, computed from its log (mpfc_drake/log.py).

One body (:func:`summarize`, :func:`run_signals`) computes what every run has: the path
error in its window (mean, max), the force along the pressing direction (its mean over the
last second), the joints' worst ratios to their bounds, the path's progress, the
controller's health (solver failures, fallbacks, sensor faults) and the run's status
(:func:`run_status`, the same rule for every arm). The task's hooks (:class:`PlaneMeasures`,
:class:`SpaceMeasures`, by the scenario's arm) supply which force, which path error and
window, which bounds, and the task's own keys:

A planar task (a curve in the arm's plane, y and f in the plane): the path error against
p~(theta, gamma) (4.41e) from 0.1 s on while theta < theta_f (Table 5.1's window), the
force the tool exerts along d(theta) (4.23) and the ratios to the controller's bounds.

A task in space (the seven-joint arm, y and f 3-D, base frame):

- path error: ||y - p~(theta, gamma)|| [m] after 0.2 s, p~ = p + d(theta) gamma (4.39) (d
  of task.py's force_direction, into the surface), theta and gamma the controller's (its
  ``reference``); for a controller without a timing law (no theta): the distance to the
  path's nearest point (2.28) instead (``path_error_reference`` says which).
- force: F_n = f_contact . N(y), the force on the tool along the surface's outward normal at
  the tool [N]; its error against F_d over the last second [%] (the largest and the mean),
  and the angle of f_contact to N [deg] (:func:`force_angle_to_normal_deg`).
- joint limits: the worst ratio over the run and the joints of |q - mid| / half-range, |q'| /
  q'_max, |u + g(q)| / tau_max (the joint's whole torque, the FRI's g(q) included) and |u| /
  tau_max (the commanded torque); <= 1 holds the limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import Scenario
from mpfc_drake.config.schema import LWR7_ARM, PLANAR_ARM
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



def controller_health(log: dict) -> tuple[bool, int | None, int | None, int | None]:
    """(monitored, fallbacks, sensor faults, solver failures) of a run: ``monitored`` False
    (a controller without diagnostics: NaN solver_ok) and the counts None, else the counts
    of the log's last row (fallback_count, sensor_fault_count) and its failed solves."""
    ok = log.get("solver_ok")
    if ok is None or not len(ok) or not np.all(np.isfinite(ok)):
        return False, None, None, None
    faults = int(log["sensor_fault_count"][-1]) if "sensor_fault_count" in log else 0
    return True, int(log["fallback_count"][-1]), faults, int(np.sum(ok < 0.5))


# -- a task in space (3-D y and f) ---------------------------------------------------------

PATH_ERROR_AFTER_S = 0.2
FORCE_WINDOW_S = 1.0
#: |f| below this counts as no contact for the angle [N].
CONTACT_THRESHOLD_N = 0.1


def force_angle_to_normal_deg(y: np.ndarray, f: np.ndarray, surface,
                              contact_threshold_N: float = 0.1) -> np.ndarray:
    """Angle [deg] (T,) between the force on the tool f (T, 3) and the surface's outward
    normal at the tool y (T, 3); NaN where |f| <= contact_threshold_N or without surface."""
    y, f = np.atleast_2d(y), np.atleast_2d(f)
    out = np.full(len(f), np.nan)
    if surface is None:
        return out
    N = np.broadcast_to(surface.outward_normal(y), f.shape)
    size = np.linalg.norm(f, axis=1)
    on = size > contact_threshold_N
    cos = np.einsum("ij,ij->i", f[on], N[on]) / size[on]
    out[on] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out


def normal_force(log: dict, task) -> np.ndarray:
    """F_n [N] per row: the force on the tool along the surface's outward normal at y."""
    if task.surface is None:
        return np.zeros(len(log["t"]))
    N = np.broadcast_to(task.surface.outward_normal(log["y"]), log["y"].shape)
    return np.einsum("ij,ij->i", log["f_contact"], N)


def joint_limit_ratios(log: dict, task) -> dict[str, np.ndarray]:
    """Per row and joint (T, 7), the ratios to the URDF's limits (module docstring):
    ``position`` |q - mid| / half-range, ``velocity`` |q'| / q'_max and, with a logged u,
    ``torque`` |u + g(q)| / tau_max and ``commanded`` |u| / tau_max."""
    limits = task.robot.limits
    mid = 0.5 * (limits.upper_rad + limits.lower_rad)
    half = 0.5 * (limits.upper_rad - limits.lower_rad)
    out = {"position": np.abs(log["q"] - mid) / half,
           "velocity": np.abs(log["v"]) / limits.velocity_rad_per_s}
    u = log.get("u")
    if u is not None and np.all(np.isfinite(u)):
        g = np.array([task.robot.gravity(q) for q in log["q"]])
        out["torque"] = np.abs(u + g) / limits.effort_N_m
        out["commanded"] = np.abs(u) / limits.effort_N_m
    return out


def _ratio(ratios: np.ndarray | None) -> tuple[float | None, int | None]:
    """(the largest of the (T, n) ``ratios`` over rows and joints, its joint 1..n)."""
    if ratios is None:
        return None, None
    r = np.max(ratios, axis=0)
    return float(r.max()), int(np.argmax(r)) + 1


def _stat(x: np.ndarray | None, q: float | None = None) -> float | None:
    if x is None or not np.all(np.isfinite(x)) or not len(x):
        return None
    return float(np.median(x) if q is None else np.percentile(x, q))


def worst_joint(log: dict, ratios: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per row, the worst joint's ratio of a task's ``joint_ratios`` (T, n): ``position``,
    ``velocity`` and, with a logged u (finite), ``torque``."""
    u = log.get("u")
    logged_u = u is not None and bool(np.all(np.isfinite(u)))
    return {k: np.max(ratios[k], axis=1) for k in ("position", "velocity", "torque")
            if k in ratios and (k != "torque" or logged_u)}


def limit_ratios(log: dict, task) -> dict[str, np.ndarray]:
    """Per row, the worst joint's ratio to its URDF limit (joint_limit_ratios, worst_joint)."""
    return worst_joint(log, joint_limit_ratios(log, task))


# -- what each task measures: the hooks of summarize() and run_signals() --------------------

class PathError(NamedTuple):
    """A run's path error [m] per row, the rows its statistics take (its window, bool per
    row) and what it is measured against."""

    error: np.ndarray
    window: np.ndarray
    reference: str


@dataclass(frozen=True)
class RunQuantities:
    """What summarize() computes once for every task, for the task's own keys (``record``):
    the force along the pressing direction [N] per row, the path error, the rows of the
    last FORCE_WINDOW_S, name -> (the largest of the task's joint_ratios, its joint 1..n)
    and the controller block's name given to summarize()."""

    force: np.ndarray
    path_error: PathError
    last_second: np.ndarray
    worst: dict[str, tuple[float | None, int | None]]
    controller: str


class PlaneMeasures:
    """The hooks of a planar task (its ForceDirection d(theta)): the force the tool exerts
    along d(theta) (4.23), the path error against p~ (4.41e) in Table 5.1's window and the
    ratios |q| / q_bound, |q'| / v_bound, |u| / u_bound of the controller section."""

    path_error_after_s = 0.1
    force_name = "force"
    """The word of the force's key (mean_force_last_second_N)."""
    torque_label = "|u|"
    #: summary.json's keys, in order.
    keys = ("scenario", "controller", "solver", "duration_s", "steps",
            "mean_path_error_after_0.1s_m", "max_path_error_after_0.1s_m", "desired_force_N",
            "mean_force_last_quarter_N", "mean_force_last_second_N", "std_force_last_quarter_N",
            "min_force_after_0.5s_N", "max_force_after_0.5s_N", "path_error_window",
            "path_progress", "theta_start", "theta_end", "theta_dot_min", "theta_dot_max",
            "max_abs_q_over_bound", "max_abs_v_over_bound", "max_abs_u_over_bound",
            "solve_time_median_s", "solve_time_p99_s", "solve_time_max_s", "solver_failures",
            "status", "reasons", "fallbacks", "sensor_faults", "torque_saturations",
            "qp_library_solves")

    def __init__(self, direction: ForceDirection, scenario: Scenario):
        self.direction, self.scenario = direction, scenario

    @property
    def desired_force_N(self) -> float:
        """F_d of the record: the admittance section's (an impedance controller's too)."""
        return self.scenario.admittance.desired_force

    def pressing_force(self, log: dict) -> np.ndarray:
        return exerted_force(log, self.direction)  # (4.23)

    def path_error(self, log: dict) -> PathError:
        # Table 5.1's window: after the 0.1 s start-up, until theta reaches theta_f (the
        # traversal; at rest at the path end the error is that of a regulator, not a follower).
        theta_f = self.scenario.path.parameter_range()[1]
        window = (log["t"] > self.path_error_after_s) & (log["theta"] < theta_f - 1e-6)
        return PathError(path_error(log, self.direction), window, "p~(theta, gamma) (4.41e)")

    def joint_ratios(self, log: dict) -> dict[str, np.ndarray]:
        c = self.scenario.controller
        return {"position": np.abs(log["q"]) / np.asarray(c.q_bound),
                "velocity": np.abs(log["v"]) / np.asarray(c.v_bound),
                "torque": np.abs(log["u"]) / np.asarray(c.u_bound)}

    def record(self, log: dict, run: RunQuantities) -> dict:
        """The planar task's own keys."""
        c, t, force = self.scenario.controller, log["t"], run.force
        last_quarter = t >= t[-1] - 0.25 * (t[-1] - t[0])
        settled = t >= 0.5
        solve = log["solve_time"]
        return {
            "controller": c.kind,
            "mean_force_last_quarter_N": float(np.mean(force[last_quarter])),
            "std_force_last_quarter_N": float(np.std(force[last_quarter])),
            "min_force_after_0.5s_N": float(np.min(force[settled])) if settled.any() else None,
            "max_force_after_0.5s_N": float(np.max(force[settled])) if settled.any() else None,
            "path_error_window": "t > 0.1 s and theta < theta_f",
            "theta_start": float(log["theta"][0]),
            "theta_dot_min": float(np.min(log["theta_dot"])),
            "theta_dot_max": float(np.max(log["theta_dot"])),
            "max_abs_q_over_bound": run.worst["position"][0],
            "max_abs_v_over_bound": run.worst["velocity"][0],
            "max_abs_u_over_bound": run.worst["torque"][0],
            "solve_time_median_s": float(np.median(solve)),
            "solve_time_p99_s": float(np.percentile(solve, 99)),
            "solve_time_max_s": float(np.max(solve)),
            "torque_saturations": int(np.sum(saturated_samples(log["u"], c.u_bound))),
            # rti: samples whose QP needed the library solver (not the KKT-certified active set)
            "qp_library_solves": int(np.sum(log["qp_path"] == QP_PATHS.index("library"))),
        }


class SpaceMeasures:
    """The hooks of a task in space (task.py's Lwr7Task): the force along the surface's
    outward normal, the path error after PATH_ERROR_AFTER_S and the ratios to
    the URDF's limits (joint_limit_ratios)."""

    path_error_after_s = PATH_ERROR_AFTER_S
    force_name = "normal_force"
    torque_label = "|u + g(q)|"
    #: summary.json's keys, in order.
    keys = ("scenario", "arm", "controller", "solver", "duration_s", "steps", "start_q_rad",
            "path_error_reference", "max_path_error_after_0.2s_m",
            "mean_path_error_after_0.2s_m", "desired_force_N",
            "mean_normal_force_last_second_N", "max_force_error_last_second_percent",
            "mean_force_error_last_second_percent", "max_force_angle_last_second_deg",
            "max_force_angle_in_contact_deg", "solver_failures", "fallbacks", "sensor_faults",
            "status", "reasons", "joint_position_ratio_max", "joint_position_ratio_joint",
            "joint_velocity_ratio_max", "joint_velocity_ratio_joint", "joint_torque_ratio_max",
            "joint_torque_ratio_joint", "commanded_torque_ratio_max",
            "commanded_torque_ratio_joint", "joint_limits_held", "update_time_median_s",
            "update_time_p99_s", "feedback_time_median_s", "feedback_time_p99_s",
            "path_progress", "theta_end")

    def __init__(self, task, scenario):
        self.task, self.scenario = task, scenario

    @property
    def desired_force_N(self) -> float:
        """F_d of the record: the admittance's, 0 without a force law."""
        a = self.scenario.admittance
        return a.desired_force if a.kind != "none" else 0.0

    def pressing_force(self, log: dict) -> np.ndarray:
        return normal_force(log, self.task)

    def path_error(self, log: dict) -> PathError:
        """Against p~(theta, gamma) (4.39), or without a timing law (no theta) against the
        path's nearest point (2.28)."""
        y, theta, window = log["y"], log.get("theta"), log["t"] >= self.path_error_after_s
        if theta is not None and np.all(np.isfinite(theta)):
            gamma = np.nan_to_num(log.get("gamma", np.zeros_like(theta)))
            return PathError(path_error({"y": y, "theta": theta, "gamma": gamma},
                                        self.task.direction), window,
                             "p~(theta, gamma) of the controller (4.39)")
        nearest = np.array([self.task.path.nearest(p) for p in y])
        return PathError(np.linalg.norm(y - self.task.path.position(nearest), axis=1), window,
                         "the nearest point of p (2.28): no timing law")

    def joint_ratios(self, log: dict) -> dict[str, np.ndarray]:
        return joint_limit_ratios(log, self.task)

    def record(self, log: dict, run: RunQuantities) -> dict:
        """The task in space's own keys: the start, the force's error against F_d and its
        angle to the normal, each joint ratio's joint, the update times."""
        a, fn, last = self.scenario.admittance, run.force, run.last_second
        pressing = a.kind != "none"
        force_err = 100.0 * np.abs(fn - a.desired_force) / a.desired_force if pressing else None
        angle = force_angle_to_normal_deg(log["y"], log["f_contact"], self.task.surface,
                                          CONTACT_THRESHOLD_N)
        contact = np.isfinite(angle)
        after = run.path_error.window
        (q_ratio, q_joint), (v_ratio, v_joint) = run.worst["position"], run.worst["velocity"]
        tau_ratio, tau_joint = run.worst.get("torque", (None, None))
        u_ratio, u_joint = run.worst.get("commanded", (None, None))
        return {
            "arm": self.scenario.arm,
            "controller": run.controller or self.scenario.controller.kind,
            "start_q_rad": np.round(self.task.q0, 6).tolist(),
            "path_error_reference": run.path_error.reference,
            "max_force_error_last_second_percent": float(force_err[last].max()) if pressing
            else None,
            "mean_force_error_last_second_percent": float(
                100.0 * abs(fn[last].mean() - a.desired_force) / a.desired_force) if pressing
            else None,
            "max_force_angle_last_second_deg": float(np.max(angle[last & contact]))
            if np.any(last & contact) else None,
            "max_force_angle_in_contact_deg": float(np.max(angle[contact & after]))
            if np.any(contact & after) else None,
            "joint_position_ratio_max": q_ratio, "joint_position_ratio_joint": q_joint,
            "joint_velocity_ratio_max": v_ratio, "joint_velocity_ratio_joint": v_joint,
            "joint_torque_ratio_max": tau_ratio, "joint_torque_ratio_joint": tau_joint,
            "commanded_torque_ratio_max": u_ratio, "commanded_torque_ratio_joint": u_joint,
            "joint_limits_held": bool(q_ratio <= 1.0 and v_ratio <= 1.0
                                      and (tau_ratio is None or tau_ratio <= 1.0)),
            "update_time_median_s": _stat(log.get("solve_time")),
            "update_time_p99_s": _stat(log.get("solve_time"), 99),
            "feedback_time_median_s": _stat(log.get("feedback_time")),
            "feedback_time_p99_s": _stat(log.get("feedback_time"), 99),
        }


#: arm -> the hooks of its task (the scenario's ``arm``).
MEASURES = {PLANAR_ARM: PlaneMeasures, LWR7_ARM: SpaceMeasures}
#: summary.json's keys that are not numbers, and the numbers simulate() adds to every one.
TEXT_KEYS = ("scenario", "arm", "controller", "solver", "start_q_rad", "path_error_reference",
             "path_error_window", "status", "reasons", "joint_limits_held")
RUN_METRICS = ("wall_time_s", "real_time_factor")
#: The numeric metrics of each arm's summary (its keys less TEXT_KEYS, plus RUN_METRICS; a
#: test keeps them in step): what ``mpfc-drake sweep --metric`` may plot.
METRICS_BY_ARM = {arm: (*(k for k in m.keys if k not in TEXT_KEYS), *RUN_METRICS)
                  for arm, m in MEASURES.items()}
#: The planar arm's numeric metrics (METRICS_BY_ARM).
NUMERIC_METRICS = METRICS_BY_ARM[PLANAR_ARM]


def task_measures(scenario, task) -> PlaneMeasures | SpaceMeasures:
    """The hooks of ``task`` (a planar task's ForceDirection, a 3-D task) by scenario.arm."""
    return MEASURES[scenario.arm](task, scenario)


# -- one body for every task ------------------------------------------------------------

def summarize(log: dict, scenario, task, controller: str = "") -> dict:
    """summary.json's metrics of a run (the module docstring) of either arm: ``task`` the
    planar task's ForceDirection, or a 3-D task (task.py's Lwr7Task: its path, surface and
    robot) with ``controller``, the controller block's name for the record."""
    measures = task_measures(scenario, task)
    c, a, t = scenario.controller, scenario.admittance, log["t"]
    last_second = t >= t[-1] - FORCE_WINDOW_S
    ratios = measures.joint_ratios(log)
    run = RunQuantities(measures.pressing_force(log), measures.path_error(log), last_second,
                        {k: _ratio(r) for k, r in ratios.items()}, controller)
    err, window = run.path_error.error, run.path_error.window
    monitored, fallbacks, sensor_faults, failures = controller_health(log)
    theta_0, theta_f = scenario.path.parameter_range()
    theta = log.get("theta")
    timed = theta is not None and len(theta) and np.all(np.isfinite(theta))
    # Share of the path traversed: 1 once theta reaches theta_f.
    progress = float((theta[-1] - theta_0) / (theta_f - theta_0)) if timed else None
    mean_last_second = float(np.mean(run.force[last_second]))
    status, reasons = run_status(
        monitored, float(t[-1] - t[0]), fallbacks or 0, sensor_faults or 0,
        {"|q|": run.worst["position"][0], "|q'|": run.worst["velocity"][0],
         measures.torque_label: run.worst.get("torque", (None, None))[0]},
        a.desired_force if force_is_asked(scenario) else None, mean_last_second, progress,
        c.path_speed if c.kind == "impedance" else c.theta_dot_bounds[1], theta_f - theta_0,
        "gamma" in log and gamma_at_bound(log["gamma"][last_second], *a.gamma_bounds))
    after = f"{measures.path_error_after_s:g}s"
    summary = {
        "scenario": scenario.name,
        "solver": c.solver if c.kind == "nmpc" else "none",
        "duration_s": float(t[-1] - t[0]),
        "steps": int(len(t)),
        f"mean_path_error_after_{after}_m": float(np.mean(err[window])) if window.any()
        else None,
        f"max_path_error_after_{after}_m": float(np.max(err[window])) if window.any()
        else None,
        "desired_force_N": measures.desired_force_N,
        f"mean_{measures.force_name}_last_second_N": mean_last_second,
        "path_progress": progress,
        "theta_end": float(theta[-1]) if timed else None,
        "solver_failures": failures,
        # ok: the run did what was asked (run_status); degraded: ``reasons`` says why; None:
        # a controller without the diagnostics port.
        "status": status,
        "reasons": reasons,
        "fallbacks": fallbacks,
        "sensor_faults": sensor_faults,
    } | measures.record(log, run)
    return {key: summary[key] for key in measures.keys}


def run_signals(log: dict, scenario, task) -> tuple[np.ndarray, np.ndarray, dict]:
    """Per row, (the force along the pressing direction [N], the path error [m], the worst
    joint's ratio to each bound: position, velocity, torque with a logged u), each as the
    task's hooks measure it (PlaneMeasures, SpaceMeasures)."""
    measures = task_measures(scenario, task)
    return (measures.pressing_force(log), measures.path_error(log).error,
            worst_joint(log, measures.joint_ratios(log)))
