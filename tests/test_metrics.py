"""mpfc_drake.metrics: one summary body for both arms, the task's hooks supplying the force,
the path error, the bounds and its own keys (synthetic logs, values computed here by hand)."""

import numpy as np
import pytest

from mpfc_drake.config import load_any_scenario, load_scenario
from mpfc_drake.metrics import PlaneMeasures, SpaceMeasures, run_signals, summarize
from mpfc_drake.task import make_lwr7_task, make_task

DURATION_S = 1.8  # judged on its goals (metrics.GOAL_MIN_DURATION_S)


def diagnostics(t) -> dict[str, np.ndarray]:
    return {"solve_time": 1e-4 + 1e-6 * np.arange(len(t)), "feedback_time": np.full(len(t), 5e-5),
            "solver_ok": np.ones(len(t)), "fallback_count": np.zeros(len(t)),
            "qp_path": np.zeros(len(t))}


@pytest.fixture(scope="module")
def planar():
    s = load_scenario("circle_force")
    direction = make_task(s).direction
    t = np.arange(0.0, DURATION_S, s.controller.period)
    K, speed = len(t), s.controller.theta_dot_bounds[1]
    theta = -2 * np.pi + speed * t
    gamma = np.full(K, 1e-3)
    offset = 1e-4 * np.sin(7.0 * t)  # the tool off p~ along d: |offset| is the path error
    y = direction.updated_path(theta, gamma) + offset[:, None] * direction(theta)
    force = 8.0 + np.linspace(0.0, 1.0, K)  # exerted along d, short of F_d = 10 N
    log = {"t": t, "theta": theta, "theta_dot": np.full(K, speed), "gamma": gamma, "y": y,
           "f_contact": -force[:, None] * direction(theta),
           "q": 0.3 * np.column_stack([np.sin(t), np.cos(t)]),
           "v": 0.1 * np.column_stack([np.cos(t), np.sin(t)]),
           "u": np.column_stack([np.linspace(-4, 4, K), np.linspace(1, -1, K)]),
           **diagnostics(t)}
    return s, direction, log, force, np.abs(offset)


@pytest.fixture(scope="module")
def space():
    s = load_any_scenario("lwr7_table_binormal")
    task = make_lwr7_task(s)
    t = np.arange(0.0, DURATION_S, s.controller.period)
    K, speed = len(t), s.controller.theta_dot_bounds[1]
    theta = task.path.theta_min + speed * t
    gamma = np.full(K, 2e-4)
    y = task.direction.updated_path(theta, gamma)
    N = task.surface.outward_normal(y)
    fn = np.full(K, 0.9 * s.admittance.desired_force)  # 10 % short of F_d
    log = {"t": t, "theta": theta, "theta_dot": np.full(K, speed), "gamma": gamma, "y": y,
           "f_contact": fn[:, None] * N, "q": np.tile(task.q0, (K, 1)),
           "v": np.zeros((K, 7)), "u": np.zeros((K, 7)), **diagnostics(t)}
    return s, task, log, fn


def test_planar_summary_is_the_common_body_with_the_planar_hooks(planar):
    s, direction, log, force, error = planar
    summary = summarize(log, s, direction, "NmpcController")
    assert tuple(summary) == PlaneMeasures.keys
    t, c = log["t"], s.controller
    window = t > 0.1
    assert summary["mean_path_error_after_0.1s_m"] == pytest.approx(error[window].mean(), rel=1e-6)
    assert summary["max_path_error_after_0.1s_m"] == pytest.approx(error[window].max(), rel=1e-6)
    last = t >= t[-1] - 1.0
    assert summary["mean_force_last_second_N"] == pytest.approx(force[last].mean())
    assert summary["min_force_after_0.5s_N"] == pytest.approx(force[t >= 0.5].min())
    assert summary["max_abs_u_over_bound"] == pytest.approx(4.0 / c.u_bound[0])
    assert summary["max_abs_q_over_bound"] == pytest.approx(
        np.max(np.abs(log["q"]) / np.asarray(c.q_bound)))
    assert summary["controller"] == "nmpc" and summary["desired_force_N"] == 10.0
    span = s.path.parameter_range()[1] - s.path.parameter_range()[0]
    assert summary["path_progress"] == pytest.approx((log["theta"][-1] + 2 * np.pi) / span)
    # the mean force over the last second is below 10 N - 0.5 N: the only goal missed
    assert summary["status"] == "degraded" and len(summary["reasons"]) == 1
    assert summary["reasons"][0].startswith("mean force over the last second 8.")


def test_space_summary_is_the_common_body_with_the_space_hooks(space):
    s, task, log, fn = space
    summary = summarize(log, s, task, "NmpcController")
    assert tuple(summary) == SpaceMeasures.keys
    assert summary["controller"] == "NmpcController" and summary["arm"] == "lwr7"
    assert summary["max_path_error_after_0.2s_m"] == pytest.approx(0.0, abs=1e-12)
    assert summary["mean_normal_force_last_second_N"] == pytest.approx(fn[0])
    assert summary["mean_force_error_last_second_percent"] == pytest.approx(10.0)
    assert summary["max_force_angle_in_contact_deg"] == pytest.approx(0.0, abs=1e-5)
    limits = task.robot.limits
    mid, half = 0.5 * (limits.upper_rad + limits.lower_rad), 0.5 * (limits.upper_rad
                                                                      - limits.lower_rad)
    assert summary["joint_position_ratio_max"] == pytest.approx(
        np.max(np.abs(task.q0 - mid) / half))
    assert summary["joint_torque_ratio_max"] == pytest.approx(
        np.max(np.abs(task.robot.gravity(task.q0)) / limits.effort_N_m))
    assert summary["commanded_torque_ratio_max"] == 0.0
    assert summary["update_time_median_s"] == pytest.approx(np.median(log["solve_time"]))
    assert summary["reasons"] == [  # 10 % short of F_d: the only goal missed
        f"mean force over the last second {fn[0]:.3g} N, outside 10 +- 0.5 N"]


@pytest.mark.parametrize("arm", ["planar", "space"])
def test_signals_are_the_summary_s_quantities_per_row(arm, planar, space):
    s, task, log = (planar if arm == "planar" else space)[:3]
    summary = summarize(log, s, task)
    force, error, ratios = run_signals(log, s, task)
    assert list(ratios) == ["position", "velocity", "torque"]
    last = log["t"] >= log["t"][-1] - 1.0
    key = "mean_force_last_second_N" if arm == "planar" else "mean_normal_force_last_second_N"
    assert summary[key] == pytest.approx(force[last].mean())
    worst_q = summary["max_abs_q_over_bound" if arm == "planar" else "joint_position_ratio_max"]
    assert worst_q == pytest.approx(ratios["position"].max())
    assert error.shape == force.shape == log["t"].shape


@pytest.mark.parametrize("arm, label", [("planar", "|u|"), ("space", "|u + g(q)|")])
def test_a_torque_beyond_its_bound_is_named_by_the_task_s_label(arm, label, planar, space):
    s, task, log = (planar if arm == "planar" else space)[:3]
    bound = (np.asarray(s.controller.u_bound) if arm == "planar"
             else task.robot.limits.effort_N_m)
    u = np.zeros_like(log["u"])
    u[-1, 0] = 2.0 * bound[0]
    if arm == "space":  # the whole torque u + g(q): twice tau_max with g(q) included
        u[-1] -= task.robot.gravity(log["q"][-1])
    summary = summarize({**log, "u": u}, s, task)
    assert f"{label} reached 2.000 times its bound" in summary["reasons"]


def test_a_planar_run_without_a_finite_torque_keeps_it_in_the_summary_not_the_signals(planar):
    s, direction, log = planar[:3]
    nan_u = {**log, "u": np.full_like(log["u"], np.nan)}
    assert "torque" not in run_signals(nan_u, s, direction)[2]
    summary = summarize(nan_u, s, direction)
    assert np.isnan(summary["max_abs_u_over_bound"])
    assert "|u| reached nan times its bound" in summary["reasons"]
