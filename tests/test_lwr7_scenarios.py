"""The seven-joint scenarios: their schema, their start, the run's plumbing."""

import json

import numpy as np
import pytest

from mpfc_drake.assembly import make_diagram
from mpfc_drake.cli import main
from mpfc_drake.config import (
    ConfigError,
    load_any_scenario,
    load_planar_scenario,
    load_scenario,
    read_scenario_file,
    scenario_from_data,
)
from mpfc_drake.lwr7.agreement import compare_at
from mpfc_drake.lwr7.joint_pd import JointPd
from mpfc_drake.metrics import limit_ratios, normal_force
from mpfc_drake.paths import Ball, Table
from mpfc_drake.simulate import simulate
from mpfc_drake.stack import stack_of
from mpfc_drake.task import START_LIMIT_MARGIN_RAD, force_direction
from mpfc_drake.task import make_lwr7_task as make_task

SCENARIOS = ("lwr7_helix", "lwr7_sphere_force", "lwr7_table_binormal")


# -- the schema ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_lwr7_scenarios_load(name):
    s = load_any_scenario(name)
    assert s.arm == "lwr7" and s.name == name
    assert s.controller.kind == "nmpc" and s.controller.solver == "rti"
    assert s.controller.period == 0.003


def test_issue_geometry():
    helix, ball, table = (load_any_scenario(n) for n in SCENARIOS)
    p = make_task(helix).path
    theta = np.linspace(-2 * np.pi, 0.0, 7)
    expected = np.stack([0.5 + 0.1 * np.cos(theta), 0.1 * np.sin(theta),
                         0.5 + 0.1 * theta / (2 * np.pi)], axis=1)
    np.testing.assert_allclose(p.position(theta), expected, atol=1e-15)
    task = make_task(ball)
    assert isinstance(task.surface, Ball) and task.surface.radius == 0.12
    c = np.array([0.55, 0.0, 0.30])
    pts = task.path.position(theta)
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), 0.12, atol=1e-15)
    # 60 deg from the top: the outward normal's angle to +z
    np.testing.assert_allclose((pts - c)[:, 2] / 0.12, np.cos(np.radians(60.0)), atol=1e-15)
    task = make_task(table)
    assert isinstance(task.surface, Table)
    ends = task.path.position(np.array([-2 * np.pi, 0.0]))
    np.testing.assert_allclose(ends, [[0.45, -0.15, 0.25], [0.45, 0.15, 0.25]], atol=1e-15)
    # the line's binormal is the table normal
    np.testing.assert_allclose(task.path.binormal(theta), np.tile([0, 0, 1.0], (7, 1)),
                               atol=1e-15)


@pytest.mark.parametrize("override, message", [
    ("path.radiuss=0.1", "path.radiuss: unknown key"),
    ("surface.kind=cube", "surface.kind: must be one of none | ball | table"),
    ("path.kind=line", "surface.kind: must be table for path.kind line"),
    ("controller.weights_w=[1, 2, 3]", "controller.weights_w: must be a list of 4"),
    ("controller.weights_posture=[1, 1, 1, 1, 1, 1, -1]", r"controller.weights_posture\[6\]"),
    ("controller.solver=ipopt", "controller.solver: must be one of rti | snopt"),
    ("controller.kind=impedance", "controller.kind: must be one of nmpc"),
    ("controller.q_bound=[1, 1, 1, 1, 1, 1, 1]", "controller.q_bound: must be empty on this"),
    ("controller.posture=[0, 0, 0, 0, 0, 0, 0]", "controller.posture: must be empty on this"),
    ("controller.theta_initial=-1", "controller.theta_initial: must be null on this arm"),
    ("controller.limit_fraction=1.5", "controller.limit_fraction: must be in"),
    ("controller.weights_r=[1, 1, 1, 1, 1, 1, 1, 0]", r"controller.weights_r\[7\]: must be > 0"),
    ("controller.qp_solver=gurobi", "controller.qp_solver: must be one of clarabel"),
    ("admittance.direction=up", "admittance.direction: must be one of normal"),
    ("robot.initial_q=[0, 0]", "robot.initial_q: must be empty or a list of 7"),
    ("surface.normal=[0, 0, 2]", "surface.normal: must be a unit vector"),
    ("environment.kind=drake_point", "environment.kind: must be one of none | spring"),
    ("admittance.desired_force=0", "admittance.desired_force: must be > 0"),
])
def test_bad_values_name_the_key(override, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.", 2)):
        load_any_scenario("lwr7_sphere_force", [override])


def test_arm_key_and_the_planar_loader():
    with pytest.raises(ConfigError, match="arm: must be lwr7"):
        scenario_from_data({"arm": "lwr8"})
    with pytest.raises(ConfigError, match="arm: must be lwr7"):
        load_any_scenario("lwr7_helix", ["arm=planar"])
    # the planar-only commands (compare, identify) refuse a seven-joint file with one line
    with pytest.raises(ConfigError, match="seven-joint LWR IV scenario"):
        load_planar_scenario("lwr7_helix")
    assert load_scenario("lwr7_helix").arm == "lwr7"  # the public loader takes either arm
    with pytest.raises(ConfigError, match="admittance.kind: must be none in free space"):
        load_any_scenario("lwr7_helix", ["admittance.kind=zero_stiffness"])


def test_the_arm_section_names_the_active_joints():
    """``arm: {joints: [...]}`` is the other spelling of the arm's name (ARM_JOINTS): the
    thesis's planar configuration [2, 4] or all seven; no arm is planar."""
    planar, seven = read_scenario_file("circle_force"), read_scenario_file("lwr7_helix")
    assert "arm" not in planar and seven["arm"] == "lwr7"
    s = scenario_from_data(planar)
    assert s.arm == "planar" and s.active_joints == (2, 4)
    for arm in ({"joints": [2, 4]}, "planar"):
        assert scenario_from_data({**planar, "arm": arm}) == s
    assert scenario_from_data(planar, ["arm.joints=[2, 4]"]) == s
    s7 = scenario_from_data(seven)
    assert s7.active_joints == (1, 2, 3, 4, 5, 6, 7)
    assert scenario_from_data({**seven, "arm": {"joints": [1, 2, 3, 4, 5, 6, 7]}}) == s7


@pytest.mark.parametrize("arm, overrides, message", [
    ({"joints": [1, 2]}, [], r"arm\.joints: must be \[2, 4\] .* or \[1, 2, 3, 4, 5, 6, 7\]"),
    ({"joints": [2.0, 4.0]}, [], r"arm\.joints: must be \[2, 4\]"),
    ({"links": 2}, [], "arm: must be a mapping of the one key joints"),
    (3, [], "arm: must be lwr7 or planar"),
    (None, ["arm=lwr7"], "arm: must be planar in a planar scenario"),
    (None, ["arm.joints=[1, 2, 3, 4, 5, 6, 7]"], "arm: must be planar in a planar scenario"),
])
def test_a_bad_arm_names_the_key(arm, overrides, message):
    data = read_scenario_file("circle_force")
    if arm is not None:
        data["arm"] = arm
    with pytest.raises(ConfigError, match=message):
        scenario_from_data(data, overrides)
    with pytest.raises(ConfigError, match="arm: must be lwr7 in a seven-joint scenario"):
        load_any_scenario("lwr7_helix", ["arm.joints=[2, 4]"])


@pytest.mark.parametrize("args", [
    ["simulate", "lwr7_table_binormal", "--set", "surface.radius=-1"],
    ["simulate", "lwr7_helix", "--duration", "-1"],
    ["simulate", "lwr7_helix", "--set", "robot.initial_q=[0, 0, 0, 0, 0, 0, 0]"],
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, args):
    out = tmp_path / "run"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert not out.exists()


def test_list_shows_them(capsys):
    assert main(["list"]) == 0
    shown = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert set(SCENARIOS) <= set(shown) and "circle_force" in shown


# -- the start -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", SCENARIOS)
def test_start_on_the_path_inside_the_limits_at_rest(name):
    scenario = load_any_scenario(name)
    task = make_task(scenario)
    limits = task.robot.limits
    assert np.all(limits.position_margin(task.q0) >= START_LIMIT_MARGIN_RAD)
    y0 = task.robot.tool_position(task.q0)
    assert np.linalg.norm(y0 - task.path.position(scenario.path.theta_min)) < 1e-9
    if task.surface is not None:  # on the surface: no force at the start
        assert abs(task.surface.penetration(y0)) < 1e-9
    # the posture is the tie-break: the start is the IK solution nearest to it among
    # nearby ones (a step along the null space of J moves away from the posture)
    J = task.robot.tool_jacobian(task.q0)
    null = np.linalg.svd(J)[2][3:]
    d0 = np.linalg.norm(task.q0 - task.posture)
    for z in null:
        for s in (-1e-3, 1e-3):
            assert np.linalg.norm(task.q0 + s * z - task.posture) > d0 - 1e-9
    # the diagram's default context is that start, at rest
    parts = make_diagram(scenario, controller=JointPd(task.robot, task.q0, 5.0, 1.0), task=task)
    context = parts.diagram.CreateDefaultContext()
    x = parts.station.GetOutputPort("state").Eval(
        parts.station.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(x[:7], task.q0)
    np.testing.assert_array_equal(x[7:], np.zeros(7))


def test_initial_q_off_the_path_is_refused():
    with pytest.raises(ConfigError, match="robot.initial_q: the start puts the tool"):
        make_task(load_any_scenario("lwr7_helix", ["robot.initial_q=[0, 0, 0, 0, 0, 0, 0]"]))


def test_unreachable_start_is_refused():
    with pytest.raises(ConfigError, match="path: point .* is not reachable"):
        make_task(load_any_scenario("lwr7_helix", ["path.center=[1.5, 0, 0.5]"]))


# -- the run's plumbing (a joint PD: the station's wiring, logs and metrics) -------------------
def test_plumbing_with_a_joint_pd_on_the_table(tmp_path):
    scenario = load_any_scenario("lwr7_table_binormal", ["simulation.duration=0.3"])
    task = make_task(scenario)
    depth = 1e-3  # the PD's set-point 1 mm below the start: it presses along the normal
    q_d = task.robot.inverse_kinematics(task.path.position(task.theta0)
                                        - depth * task.surface.outward_normal(), task.q0)
    parts = make_diagram(scenario, controller=JointPd(task.robot, q_d, 5.0, 1.0), task=task)
    result = simulate(scenario, parts=parts)
    log, summary = result.log, result.summary
    T = len(log["t"])
    assert T == 101  # rows k = 0..100 at t_k = k * 3 ms
    np.testing.assert_allclose(log["t"], 0.003 * np.arange(T), atol=1e-12)
    assert log["q"].shape == (T, 7) and log["v"].shape == (T, 7)
    assert log["y"].shape == (T, 3) and log["f_contact"].shape == (T, 3)
    assert log["u"].shape == (T, 7)
    np.testing.assert_array_equal(log["q"][0], task.q0)
    # the force on the tool along the table's normal, pressing (positive), and 0 deg off it
    fn = log["f_contact"][-1] @ np.array([0, 0, 1.0])
    assert fn > 0.5
    assert summary["max_force_angle_in_contact_deg"] < 1e-6
    assert summary["mean_normal_force_last_second_N"] > 0.0
    assert summary["joint_limits_held"] is True
    assert summary["solver_failures"] is None and summary["status"] is None  # a joint PD
    assert summary["path_error_reference"].startswith("the nearest point")
    # the path error: the tool's distance to the line, about the depth it was pushed in
    assert 0.2 * depth < summary["max_path_error_after_0.2s_m"] < 2 * depth
    json.dumps(summary)  # JSON-serializable


def test_pressing_direction_points_into_the_ball():
    scenario = load_any_scenario("lwr7_sphere_force")
    task = make_task(scenario)
    d = force_direction(scenario, task.path)
    theta = np.linspace(-2 * np.pi, 0.0, 9)
    c = np.array(task.surface.center)
    inward = -(task.path.position(theta) - c) / task.surface.radius
    np.testing.assert_allclose(d(theta), inward, atol=1e-15)
    h = 1e-6
    np.testing.assert_allclose(d.derivative(theta), (d(theta + h) - d(theta - h)) / (2 * h),
                               atol=1e-8)
    p, dp, dd0, dd1 = d.path_terms(theta)
    np.testing.assert_array_equal(dd0, d(theta))
    np.testing.assert_array_equal(dd1, d.derivative(theta))
    # the ball pushes the tool out with 5 N: the tool exerts +5 N along d (4.23)
    assert d.exerted_force(-1.0, -5.0 * d(-1.0)) == pytest.approx(5.0, abs=1e-12)
    # gamma > 0: the updated path lies gamma deep in the ball (4.39)
    depth = task.surface.penetration(d.updated_path(-1.0, 0.002))
    assert depth == pytest.approx(0.002, abs=1e-15)


def test_figures_of_a_run(tmp_path, monkeypatch):
    scenario = load_any_scenario("lwr7_sphere_force", ["simulation.duration=0.1"])
    task = make_task(scenario)
    parts = make_diagram(scenario, controller=JointPd(task.robot, task.q0, 5.0, 1.0), task=task)
    log = simulate(scenario, parts=parts).log
    from mpfc_drake.plots import run as plots

    drawn = {}
    save = plots.save_figure
    monkeypatch.setattr(plots, "save_figure",
                        lambda fig, out: drawn.setdefault(out.name, fig) and save(fig, out))
    written = stack_of(scenario).write_figures(log, scenario, tmp_path, parts)
    assert written == [tmp_path / "lwr7.png", tmp_path / "lwr7_criteria.png"]
    assert sorted(drawn) == sorted(p.name for p in tmp_path.iterdir()) == [
        "lwr7.png", "lwr7_criteria.png"]
    ratios = limit_ratios(log, task)
    assert set(ratios) == {"position", "velocity", "torque"}
    assert all(r.shape == log["t"].shape for r in ratios.values())
    ax_e, ax_f, ax_r = drawn["lwr7_criteria.png"].axes
    assert ax_e.get_title() == "no sample after 0.2 s"  # a 0.1 s run: no path error drawn
    assert ax_e.get_yscale() == "log" and ax_e.get_ylabel() == "path error [m]"
    np.testing.assert_allclose(ax_f.lines[0].get_ydata(), normal_force(log, task))
    f_d = scenario.admittance.desired_force
    assert sorted(ln.get_ydata()[0] for ln in ax_f.lines[1:]) == pytest.approx(
        [0.98 * f_d, f_d, 1.02 * f_d])  # F_d +- 2 %
    assert [ln.get_label() for ln in ax_r.lines[:3]] == list(ratios)
    for line, r in zip(ax_r.lines, ratios.values(), strict=False):
        np.testing.assert_allclose(line.get_ydata(), r)
    fig = drawn["lwr7.png"]
    assert fig.get_suptitle() == scenario.name
    np.testing.assert_array_equal(fig.axes[1].lines[1].get_xdata(), log["y"][:, 0])
    # held at the start by the PD (and the FRI's g(q)): the worst position ratio is q0's
    limits = task.robot.limits
    assert ratios["position"][0] == pytest.approx(np.max(np.abs(task.q0) / limits.upper_rad))


def test_pressing_direction_on_the_table_is_minus_the_binormal():
    scenario = load_any_scenario("lwr7_table_binormal")
    task = make_task(scenario)
    d = force_direction(scenario, task.path)
    theta = np.linspace(-2 * np.pi, 0.0, 5)
    down = np.tile([0.0, 0.0, -1.0], (5, 1))
    np.testing.assert_allclose(d(theta), down, atol=1e-15)
    _, _, d0, d1 = d.path_terms(theta)
    np.testing.assert_allclose(d0, down, atol=1e-15)
    np.testing.assert_allclose(d1, 0.0, atol=1e-15)


# -- the closed loops: the n-joint NMPC (rti, 3 ms) on the station, short runs ---------------
@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """DIR of `simulate NAME --duration 0.45 --plot --out DIR` for the three scenarios."""
    runs = {}
    for name in SCENARIOS:
        out = tmp_path_factory.mktemp(name) / "run"
        assert main(["simulate", name, "--duration", "0.45", "--plot", "--out", str(out)]) == 0
        runs[name] = out
    return runs


@pytest.mark.parametrize("name", SCENARIOS)
def test_short_closed_loop_meets_what_a_short_run_can(short_runs, name):
    out = short_runs[name]
    assert {"log.npz", "summary.json", "scenario.yaml", "lwr7.png",
            "lwr7_criteria.png"} <= {p.name for p in out.iterdir()}
    log = np.load(out / "log.npz")
    T = len(log["t"])
    assert T == 151  # rows k = 0..150
    for key, width in (("q", 7), ("v", 7), ("u", 7), ("y", 3), ("f_contact", 3)):
        assert log[key].shape == (T, width), key
    for key in ("theta", "theta_dot", "gamma", "gamma_dot", "solve_time", "solver_ok",
                "timing_input", "saturated_count"):
        assert log[key].shape == (T,), key
    s = json.loads((out / "summary.json").read_text())
    assert s["controller"] == "NmpcController" and s["solver"] == "rti"
    assert s["path_error_reference"].startswith("p~(theta, gamma)")
    assert s["max_path_error_after_0.2s_m"] <= 1e-5
    assert s["solver_failures"] == 0 and s["status"] == "ok"
    assert s["joint_limits_held"] is True
    assert s["theta_end"] > -2 * np.pi  # it moves along the path
    # y is the tool point of the logged q (the log's y is the station's h(q))
    task = make_task(load_any_scenario(name))
    np.testing.assert_allclose(log["y"][-1], task.robot.tool_position(log["q"][-1]),
                               atol=1e-12)
    if name != "lwr7_helix":
        # in contact from the first samples on, the force along the surface normal
        assert s["max_force_angle_in_contact_deg"] <= 3.0
        fn = normal_force({"y": log["y"], "f_contact": log["f_contact"], "t": log["t"]},
                          task)
        assert 0.5 * s["desired_force_N"] < fn[-1] < 1.02 * s["desired_force_N"]
    else:
        assert np.all(log["f_contact"] == 0.0)


def test_meshcat_recording_of_a_force_scenario(tmp_path):
    """meshcat.html holds the path, the table, the arm and the animated force arrow, whose
    last length is the last logged force (lwr7/meshcat_scene.py: 0.01 m per N)."""
    import base64
    import re

    msgpack = pytest.importorskip("msgpack")
    out = tmp_path / "run"
    assert main(["simulate", "lwr7_table_binormal", "--duration", "0.3", "--meshcat",
                 "--out", str(out)]) == 0
    page = (out / "meshcat.html").read_text()
    commands = [msgpack.unpackb(base64.b64decode(b)) for b in re.findall(
        r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', page)]
    paths = {c.get("path") for c in commands}
    for name in ("/lwr7/path", "/lwr7/surface", "/lwr7/force/shaft", "/lwr7/tool"):
        assert name in paths, name
    assert any(str(p).startswith("/drake/visualizer") for p in paths)  # the arm
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {(a["path"], t["name"]): t["keys"] for a in animation["animations"]
              for t in a["clip"]["tracks"]}
    scale = tracks[("/lwr7/force/shaft", ".scale")]
    with np.load(out / "log.npz") as log:
        f_last = np.linalg.norm(log["f_contact"][-1])
    assert f_last > 1.0
    assert scale[-1]["value"][2] == pytest.approx(0.01 * f_last, rel=0.05)


def test_report_of_a_run_draws_its_figures(short_runs, tmp_path):
    """`mpfc-drake report` of a seven-joint run folder without figures draws them."""
    import shutil

    run = tmp_path / "run"
    run.mkdir()
    for name in ("log.npz", "summary.json", "scenario.yaml"):
        shutil.copy(short_runs["lwr7_sphere_force"] / name, run / name)
    assert main(["report", str(run)]) == 0
    page = (run / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 2
    assert "lwr7_criteria.png" in page


def test_snopt_agrees_with_the_converged_rti_on_sampled_states(short_runs):
    """On states of the ball run (in contact, moving), SNOPT started at the converged RTI's
    plan finds no better point: the first inputs and the costs agree; and the closed loop's
    one warm RTI step a sample applied nearly that optimum's u_0."""
    name = "lwr7_sphere_force"
    with np.load(short_runs[name] / "log.npz") as npz:
        log = {k: npz[k] for k in npz.files}
    for r in compare_at(load_any_scenario(name), log, [60, 149]):
        assert r["rti_ok"]
        assert r["du0_rti_snopt_N_m"] < 1e-3 * max(1.0, r["max_abs_u0_N_m"])
        assert r["cost_relative_difference"] < 1e-6  # SNOPT found nothing cheaper
        assert r["du0_closed_loop_snopt_N_m"] < 0.05 * max(1.0, r["max_abs_u0_N_m"])


def test_diagram_command_renders_the_seven_joint_diagram(tmp_path):
    out = tmp_path / "d.dot"
    assert main(["diagram", "lwr7_table_binormal", "--out", str(out)]) == 0
    dot = out.read_text()
    # the planar diagram's one logger of every signal (diagram.add_loggers(one_sink=True))
    assert "station" in dot and "controller" in dot and "log_signals" in dot


# -- the whole scenarios against their criteria (slow: 17.49 s each, ~40 s wall) ----------
@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_whole_scenario_meets_the_issue_criteria(name, tmp_path):
    """The criteria but the update time (a wall time: benchmarks/
    bench_lwr7_scenarios.py prints it)."""
    out = tmp_path / "run"
    assert main(["simulate", name, "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["duration_s"] == pytest.approx(17.493)
    assert s["max_path_error_after_0.2s_m"] <= 1e-5
    assert s["solver_failures"] == 0 and s["fallbacks"] == 0
    assert s["joint_limits_held"] is True
    assert max(s["joint_position_ratio_max"], s["joint_velocity_ratio_max"],
               s["joint_torque_ratio_max"]) <= 1.0
    assert s["path_progress"] == pytest.approx(1.0, abs=1e-4)  # theta reaches theta_f
    if name != "lwr7_helix":
        assert s["max_force_error_last_second_percent"] <= 2.0
        assert s["max_force_angle_last_second_deg"] <= 3.0
