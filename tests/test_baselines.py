"""The thesis's other controllers: impedance (3.16) and its static trade-off
(3.27, Fig. 3.4, (3.30)), feedback linearization (Sec. 4.1)."""

import numpy as np
import pytest
from _formulas import ellipse_residual, predictive_impedance_steady_force

from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.impedance import optimal_locus, static_impedance


@pytest.mark.parametrize("k_d", [500.0, 2000.0, 8000.0])
def test_impedance_without_integral_term_is_the_static_tradeoff(k_d):
    """(3.16) with impedance_force_gain 0 against the flat 5e3 N/m wall: the steady force and
    depth of (3.27), F_d k_e / (K_d + k_e) and F_d / (K_d + k_e), within 1 %."""
    scenario = load_scenario("impedance_tradeoff", [f"controller.impedance_stiffness={k_d}",
                                                    "simulation.duration=0.8"])
    result = simulate(scenario)
    log, direction = result.log, result.parts.direction
    last = log["t"] >= log["t"][-1] - 0.3
    force = exerted_force(log, direction)
    depth = np.sum(direction(log["theta"]) * (log["y"] - direction.path.position(log["theta"])),
                   axis=1)
    F_d, k_e = scenario.admittance.desired_force, scenario.environment.stiffness
    offset, f_e = static_impedance(F_d, k_e, k_d)
    assert np.mean(force[last]) == pytest.approx(f_e, rel=0.01)
    assert np.mean(depth[last]) == pytest.approx(offset, rel=0.01)
    assert f_e == pytest.approx(F_d * k_e / (k_d + k_e))  # short of F_d: the trade-off
    assert np.all(log["gamma"] == 0.0)  # no integral term


def test_optimal_loci_lie_on_the_ellipse():
    """Fig. 3.4: with k_d = k_mod^2 / k_e (3.29) the optimal (y, f_e) lie on (3.30)."""
    f_d, y_d = 60000.0, 2.0  # the thesis's Fig. 3.4
    k_env = np.logspace(-3, 12, 500)
    for k_mod in (1e4, 3e4, 1e5):
        y, f_e = optimal_locus(f_d, y_d, k_mod, k_env)
        assert np.max(np.abs(ellipse_residual(y, f_e, f_d, y_d, k_mod))) < 1e-9
        # soft environments: position control (y -> y_d); stiff ones: force control (f -> f_d)
        assert y[0] == pytest.approx(y_d, rel=1e-6) and f_e[-1] == pytest.approx(f_d, rel=1e-6)
    # a point off the optimum (k_d = 2 k_mod^2 / k_e) is off the ellipse
    y, f_e = static_impedance(f_d, 8000.0, 2 * 3e4**2 / 8000.0, y_d)
    assert abs(ellipse_residual(y, f_e, f_d, y_d, 3e4)) > 1e-3


def test_feedback_linearization_presses_the_force_along_the_circle():
    scenario = load_scenario("circle_force", ["controller.kind=feedback_linearization",
                                              "controller.path_speed=0.4"])
    result = simulate(scenario, 1.0)
    s = result.summary
    assert s["mean_force_last_quarter_N"] == pytest.approx(10.0, rel=0.01)
    assert s["mean_path_error_after_0.1s_m"] < 1e-4
    assert s["max_abs_u_over_bound"] <= 1.0
    assert result.log["theta"][-1] > result.log["theta"][0] + 0.3


def test_feedback_linearization_refuses_a_tangential_force():
    with pytest.raises(ConfigError, match="admittance.direction"):
        load_scenario("circle_force", ["controller.kind=feedback_linearization",
                                       "admittance.direction=tangential"])


def test_compare_writes_its_table_and_figures(tmp_path):
    import csv

    from mpfc_drake.compare import plot_impedance_tradeoff, run_compare

    out = tmp_path / "cmp"
    run_compare(out, 1.0, ["impedance_3.16", "feedback_linearization"], ["circle_10N"],
                tradeoff=False)
    plot_impedance_tradeoff(out, [(2000.0, 1.43e-3, 7.14)])

    rows = list(csv.DictReader((out / "compare.csv").open()))
    assert [(r["controller"], r["task"]) for r in rows] == [
        ("impedance_3.16", "circle_10N"), ("feedback_linearization", "circle_10N")]
    for col in ("path_error_m", "force_error_pct", "overshoot_pct", "settling_s",
                "max_u_over_bound", "update_median_s"):
        assert all(np.isfinite(float(r[col])) or col == "settling_s" for r in rows), col
    # (3.16) without integral term stays short of F_d by (3.27); the linearization reaches it
    pure, fl = (float(r["force_error_pct"]) for r in rows)
    assert pure == pytest.approx(100 * 2000 / (2000 + 5000), abs=3.0)
    assert fl < 1.0
    for name in ("compare_force.png", "compare_path_error.png", "impedance_tradeoff.png"):
        assert (out / name).stat().st_size > 10_000


def test_compare_refuses_an_unknown_controller(tmp_path, capsys):
    from mpfc_drake.cli import main

    assert main(["compare", "--controllers", "pid", "--out", str(tmp_path / "x")]) == 2
    assert "--controllers: 'pid'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_predictive_impedance_trades_force_against_path_error():
    """(3.31): the force error in the NMPC cost beside the path error: at rest on the wall the
    force is the static trade-off of (3.25), F_d c / (1 + c), c = w_f k^_e k_e / w_1 (c = 1
    here: half the desired force), not F_d as with the admittance constraint."""

    scenario = load_scenario("circle_force", ["controller.kind=predictive_impedance",
                                              "controller.force_weight=2000"])
    result = simulate(scenario, 1.0)
    k_e = scenario.environment.stiffness
    expected = predictive_impedance_steady_force(10.0, 2000.0, scenario.controller.weights_w[0],
                                                 k_e, k_e)
    assert expected == pytest.approx(5.0)
    assert result.summary["mean_force_last_quarter_N"] == pytest.approx(expected, rel=0.01)
    assert result.parts.controller.ocp.nx == 6  # no admittance state
    assert result.summary["fallbacks"] == 0


def test_predictive_impedance_needs_the_real_time_iteration():
    with pytest.raises(ConfigError, match="controller.solver"):
        load_scenario("circle_force", ["controller.kind=predictive_impedance",
                                       "controller.solver=snopt"])


def test_forward_simulation_compensation_predicts_the_model_motion():
    """Sec. 2.3.2: forward-simulating the stored state with the stored inputs over the delay
    moves the delayed force as far as the model's tool moves; with the model's own motion as
    the 'measured' one, force_shift gives the same force."""
    from mpfc_drake.diagram import make_diagram

    blocks = {}
    for method in ("forward_simulation", "force_shift"):
        s = load_scenario("force_delay", ["controller.delay_compensation=true",
                                          f"controller.delay_compensation_method={method}"])
        blocks[method] = make_diagram(s).controller
    fwd, shift = blocks["forward_simulation"], blocks["force_shift"]
    ocp = fwd.ocp
    rng = np.random.default_rng(0)
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(-6.0), 1.0)
    x = np.concatenate([q0, [0.05, -0.03], [-6.0, 0.2, 0.0, 0.0]])
    rows = []
    for _ in range(5):  # the delay: 5 samples of (q, v, u)
        u = rng.uniform(-1, 1, 2)
        rows.append(np.concatenate([x[:4], u]))
        x = ocp.step(x, np.array([*u, 0.0]), np.zeros(ocp.n_param))
    Y = np.array(rows[::-1])  # newest first
    f_meas = np.array([-3.0, 9.0])
    f_fwd, Y_next = fwd._compensate(f_meas, None, Y, -6.0, x)
    y_then, y_now = ocp.robot.tool_position(rows[0][:2]), ocp.robot.tool_position(x[:2])
    f_shift, _ = shift._compensate(f_meas, y_now, np.array([y_then] * 5), -6.0)
    assert np.linalg.norm(y_now - y_then) > 1e-4  # the tool moved over the delay
    np.testing.assert_allclose(f_fwd, f_shift, atol=1e-9)
    assert not np.allclose(f_fwd, f_meas)
    np.testing.assert_allclose(Y_next[0, :4], x[:4])  # the newest state, its input to come


def test_compare_stiffness_step_steps_the_wall():
    """compare's stiffness_step task: the wall's k_e steps at half the run (the force law
    rebuilt, PathSurfaceEnvironment.set_stiffness), so the force overshoots after the step;
    without the step the same run settles at F_d (its overshoot 0)."""
    from mpfc_drake.compare import run_one, task_scenario

    row, trace = run_one(task_scenario("impedance", "stiffness_step", 1.0))
    force, t = trace["force"], trace["t"]
    assert row["overshoot_pct"] > 50.0  # 196 % over 3 s
    assert np.max(force[t >= 0.5]) > 1.5 * np.max(force[(t > 0.3) & (t < 0.5)])
