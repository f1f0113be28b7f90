"""The seven-joint run's log and figure: a short Lwr7Station run (zero torque, the tool
pressed into the table) logged by VectorLogSinks, written to log.npz and plotted."""

import numpy as np
import pytest
from _paths import task_ball
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from mpfc_drake.assembly import add_loggers
from mpfc_drake.log import read_loggers, write_log
from mpfc_drake.lwr7.paths import task_table, task_table_line
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.metrics import force_angle_to_normal_deg
from mpfc_drake.plots.run import check_log, plot_lwr7_run


@pytest.fixture(scope="module")
def pressed_log():
    robot = Lwr7Model()
    line = task_table_line()
    start = line.position(line.theta_min) - np.array([0.0, 0.0, 0.002])  # 2 mm in
    builder = DiagramBuilder()
    station = builder.AddSystem(Lwr7Station(task_table(),
                                            q0=robot.inverse_kinematics(start, POSTURE_RAD)))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("u"))
    loggers = add_loggers(builder, station, None, period_s=0.005)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.1)
    return read_loggers(loggers, simulator.get_context())


def test_the_log_has_the_issue_fields_and_the_table_pushes_along_its_normal(pressed_log):
    log = pressed_log
    T = check_log(log)
    assert T == 20 and log["q"].shape == (T, 7) and log["y"].shape == (T, 3)
    assert log["f_contact"].shape == (T, 3)
    assert log["f_contact"][0, 2] > 1.0  # 2 mm into the spring: the table pushes up
    angle = force_angle_to_normal_deg(log["y"], log["f_contact"], task_table())
    assert np.nanmax(angle) < 1e-6  # frictionless contact: along the normal
    assert np.isnan(force_angle_to_normal_deg(log["y"], log["f_contact"], None)).all()


def test_the_figure_and_log_npz_are_written(pressed_log, tmp_path, monkeypatch):
    from mpfc_drake.plots import run as plots

    drawn = []
    save = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda fig, out: drawn.append(fig) or save(fig, out))
    out = plot_lwr7_run(pressed_log, task_table_line(), task_table(),
                        tmp_path / "lwr7.png", title="pressed table")
    assert out == tmp_path / "lwr7.png" and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = drawn
    assert fig.get_suptitle() == "pressed table"
    _, top, side, ax_f, ax_a = fig.axes  # 3-D view, top and side views, force, angle
    y, f = pressed_log["y"], pressed_log["f_contact"]
    for ax, (i, j), name in ((top, (0, 1), "top (x-y)"), (side, (0, 2), "side (x-z)")):
        assert ax.get_title() == name
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("xyz"[i] + " [m]", "xyz"[j] + " [m]")
        tool = ax.lines[1]  # the path first, then the tool
        np.testing.assert_array_equal(tool.get_xdata(), y[:, i])
        np.testing.assert_array_equal(tool.get_ydata(), y[:, j])
    np.testing.assert_array_equal(ax_f.lines[0].get_xdata(), pressed_log["t"])
    np.testing.assert_allclose(ax_f.lines[0].get_ydata(), np.linalg.norm(f, axis=1))
    assert ax_f.get_ylabel() == "force [N]"
    np.testing.assert_allclose(ax_a.lines[0].get_ydata(),
                               force_angle_to_normal_deg(y, f, task_table()))
    assert ax_a.get_ylabel() == "angle f to normal [deg]" and ax_a.get_title() == ""
    npz = np.load(write_log(pressed_log, tmp_path / "log.npz"))
    assert {"t", "q", "y", "f_contact"} <= set(npz.files)
    np.testing.assert_array_equal(npz["y"], pressed_log["y"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "lwr7.png"]


def test_force_angle_to_the_ball_normal_and_bad_logs():
    ball = task_ball()
    top = np.array(ball.center) + [0.0, 0.0, ball.radius]
    f = np.array([[0.0, 0.0, 5.0], [5.0, 0.0, 5.0], [0.0, 0.0, 0.01]])
    angle = force_angle_to_normal_deg(np.tile(top, (3, 1)), f, ball)
    np.testing.assert_allclose(angle[:2], [0.0, 45.0], atol=1e-12)
    assert np.isnan(angle[2])  # below the contact threshold
    good = {"t": np.zeros(4), "q": np.zeros((4, 7)), "y": np.zeros((4, 3)),
            "f_contact": np.zeros((4, 3))}
    with pytest.raises(ValueError, match="log: missing field 'f_contact'"):
        check_log({k: v for k, v in good.items() if k != "f_contact"})
    with pytest.raises(ValueError, match=r"log.y: must have shape \(T, 3\)"):
        check_log({**good, "y": np.zeros((4, 2))})
