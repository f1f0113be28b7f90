"""mpfc_drake.plots: figures from a synthetic log (panels, axes, data), the logged timing input."""

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import load_scenario
from mpfc_drake.paths import make_path
from mpfc_drake.plots import plot_force_comparison, plot_run, plot_run_grid
from mpfc_drake.plots import run as plots  # the private helpers of one run's figures

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
K = 50


def synthetic_log(scenario, direction, force=10.0, seed=0) -> dict[str, np.ndarray]:
    """Every key of collect_log with its shape: the tool on the path, pressing ``force``."""
    rng = np.random.default_rng(seed)
    period = scenario.controller.period
    t = period * np.arange(K)
    theta = -2 * math.pi + 0.2 * t
    gamma = 1e-3 * (1 - np.exp(-t / 0.05))
    y = direction.updated_path(theta, gamma) + 1e-5 * rng.standard_normal((K, 2))
    f_contact = -force * direction(theta)  # force on the tool: minus the exerted one
    return {
        "t": t,
        "q": 0.5 * np.column_stack([np.sin(t), np.cos(t)]),
        "v": 0.1 * np.column_stack([np.cos(t), -np.sin(t)]),
        "v_est": 0.1 * np.column_stack([np.cos(t), -np.sin(t)]) + 1e-3,
        "u": np.column_stack([np.linspace(-5, 5, K), np.linspace(2, -2, K)]),
        "y": y,
        "theta": theta,
        "theta_dot": np.full(K, 0.2),
        "gamma": gamma,
        "gamma_dot": np.gradient(gamma, t),
        "f_contact": f_contact,
        "f_measured": f_contact + 0.1 * rng.standard_normal((K, 2)),
        "solve_time": 1e-4 * (1 + rng.random(K)),
        "solver_ok": np.ones(K),
        "cost": np.ones(K),
        "iterations": np.ones(K),
        "fallback_count": np.zeros(K),
        "saturated_count": np.zeros(K),
        "timing_input": np.linspace(1.0, -1.0, K),
    }


@pytest.fixture(scope="module")
def setup():
    s = load_scenario("impedance_circle")
    direction = ForceDirection(make_path(s.path), s.admittance.direction, s.admittance.axis)
    return s, direction


@pytest.fixture
def synthetic(setup):
    """The scenario, its force direction and a synthetic log of it."""
    s, direction = setup
    return s, direction, synthetic_log(s, direction)


@pytest.fixture
def figures(monkeypatch):
    """The matplotlib figures the plots module saves, by file name."""
    saved = {}
    original = plots.save_figure

    def keep(fig, path):
        saved[Path(path).name] = fig
        return original(fig, path)

    monkeypatch.setattr(plots, "save_figure", keep)
    return saved


def _assert_png(path, fig):
    """The file is the figure's PNG: its pixel size is the figure's size at the module's DPI."""
    with Image.open(path) as image:
        assert image.format == "PNG", path
        width, height = image.size
    expected = fig.get_size_inches() * plots.DPI
    assert abs(width - expected[0]) <= 1 and abs(height - expected[1]) <= 1, path


def _lines(ax):
    """The data lines of an axis (bounds and references are axhlines: constant y)."""
    return [ln for ln in ax.lines if list(ln.get_xdata()) != [0, 1]]


def _hlines(ax):
    """The y values of an axis's horizontal reference lines (bounds, F_d, the period)."""
    return sorted(float(ln.get_ydata()[0]) for ln in ax.lines
                  if list(ln.get_xdata()) == [0, 1])


def test_plot_run_writes_every_figure(setup, tmp_path, figures):
    s, direction = setup
    paths = plot_run(synthetic_log(s, direction), s, direction, tmp_path / "figs")
    names = {p.name for p in paths}
    assert names == {"path.png", "force.png", "torques.png", "timing_law.png", "joints.png",
                     "computation_time.png", "path_error.png"}
    assert set(figures) == names
    for p in paths:
        assert p.parent == tmp_path / "figs"
        _assert_png(p, figures[p.name])
        assert figures[p.name].get_suptitle().startswith(f"{s.name}: ")


def test_torques_figure_draws_u_within_its_bounds(synthetic, tmp_path, figures):
    s, direction, log = synthetic
    plots._plot_torques(log, s, tmp_path)
    axes = figures["torques.png"].axes
    assert len(axes) == 2
    ub = s.controller.u_bound
    for i, (ax, joint) in enumerate(zip(axes, (2, 4), strict=True)):
        (line,) = _lines(ax)
        np.testing.assert_array_equal(line.get_xdata(), log["t"])
        np.testing.assert_array_equal(line.get_ydata(), log["u"][:, i])
        assert ax.get_ylabel() == f"$u_{joint}$ [N m]"
        assert _hlines(ax) == [-ub[i], ub[i]]
    assert axes[0].get_xlabel() == "" and axes[1].get_xlabel() == "t [s]"


def test_joints_figure_draws_q_and_true_and_estimated_v(synthetic, tmp_path, figures):
    s, direction, log = synthetic
    plots._plot_joints(log, s, tmp_path)
    axes = figures["joints.png"].axes
    assert len(axes) == 4
    c = s.controller
    for i, joint in enumerate((2, 4)):
        ax_q, ax_v = axes[i], axes[2 + i]
        (q_line,) = _lines(ax_q)
        np.testing.assert_array_equal(q_line.get_ydata(), log["q"][:, i])
        assert ax_q.get_ylabel() == f"$q_{joint}$ [rad]"
        assert _hlines(ax_q) == [-c.q_bound[i], c.q_bound[i]]
        true, estimate = _lines(ax_v)
        np.testing.assert_array_equal(true.get_ydata(), log["v"][:, i])
        np.testing.assert_array_equal(estimate.get_ydata(), log["v_est"][:, i])
        assert "true" in true.get_label() and "estimate" in estimate.get_label()
        assert ax_v.get_ylabel() == f"$\\dot q_{joint}$ [rad/s]"
        assert _hlines(ax_v) == [-c.v_bound[i], c.v_bound[i]]


def test_computation_time_figure_draws_the_updates_and_the_period(synthetic, tmp_path, figures):
    s, direction, log = synthetic
    plots._plot_computation_time(log, s, tmp_path)
    (ax,) = figures["computation_time.png"].axes
    (update,) = _lines(ax)  # the synthetic log has no feedback_time
    np.testing.assert_array_equal(update.get_xdata(), log["t"][1:])  # the cold start left out
    np.testing.assert_allclose(update.get_ydata(), 1e3 * log["solve_time"][1:])
    assert f"median {np.median(1e3 * log['solve_time'][1:]):.2f} ms" in update.get_label()
    assert _hlines(ax) == [pytest.approx(1e3 * s.controller.period)]
    assert ax.get_ylabel() == "computation time [ms]" and ax.get_xlabel() == "t [s]"
    assert ax.get_ylim()[0] == 0.0


def test_path_error_figure_draws_the_error_against_the_updated_path(synthetic, tmp_path, figures):
    from mpfc_drake.metrics import path_error

    s, direction, log = synthetic
    plots._plot_path_error(log, s, direction, tmp_path)
    (ax,) = figures["path_error.png"].axes
    (line,) = ax.lines
    expected = np.linalg.norm(log["y"] - direction.updated_path(log["theta"], log["gamma"]),
                              axis=1)
    np.testing.assert_allclose(path_error(log, direction), expected)
    np.testing.assert_allclose(line.get_ydata(), expected)  # every sample is > 0 here
    assert ax.get_yscale() == "log"
    assert ax.get_ylabel() == "path error [m]"


def test_plot_run_names_draws_only_those(synthetic, tmp_path):
    s, direction, log = synthetic
    paths = plot_run(log, s, direction, tmp_path, names=["joints", "path"])
    assert [p.name for p in paths] == ["path.png", "joints.png"]  # plot_run's order
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joints.png", "path.png"]
    with pytest.raises(ValueError, match="stiffness"):  # not drawn at a constant k_e
        plot_run(log, s, direction, tmp_path, names=["stiffness"])


def test_plot_run_without_environment_skips_force(setup, tmp_path):
    s, direction = setup
    s = load_scenario("impedance_circle", ["environment.kind=none"])
    paths = plot_run(synthetic_log(s, direction), s, direction, tmp_path)
    assert "force.png" not in {p.name for p in paths}
    assert "stiffness.png" not in {p.name for p in paths}


def test_plot_force_comparison(setup, tmp_path, figures):
    s, direction = setup
    runs = [(f"k_e = {k:g} N/m", synthetic_log(s, direction, force=f, seed=i))
            for i, (k, f) in enumerate([(5e3, 9.0), (1e4, 10.0), (5e4, 11.0)])]
    out = plot_force_comparison(runs, direction, 10.0, tmp_path / "sweep" / "force.png")
    assert out == tmp_path / "sweep" / "force.png"
    (ax,) = figures["force.png"].axes
    _assert_png(out, figures["force.png"])
    lines = _lines(ax)
    assert [ln.get_label() for ln in lines] == [label for label, _ in runs]
    for line, (_, log), f in zip(lines, runs, (9.0, 10.0, 11.0), strict=True):
        np.testing.assert_array_equal(line.get_xdata(), log["t"])
        np.testing.assert_allclose(line.get_ydata(), f)  # the exerted force along d
    assert _hlines(ax) == [10.0]  # F_d
    assert ax.get_xlabel() == "t [s]" and ax.get_ylabel() == "force along d [N]"
    # per-run directions, the sensed force, no F_d
    by_label = {label: direction for label, _ in runs}
    plot_force_comparison(runs, by_label, None, tmp_path / "f2.png", key="f_measured")
    (ax,) = figures["f2.png"].axes
    for line, (_, log) in zip(_lines(ax), runs, strict=True):
        np.testing.assert_allclose(line.get_ydata(),
                                   [direction.exerted_force(th, f) for th, f in
                                    zip(log["theta"], log["f_measured"], strict=True)])
    assert _hlines(ax) == []




def test_force_figure_has_measured_and_applied_in_separate_panels(synthetic, tmp_path, figures):
    s, direction, log = synthetic
    plots._plot_force(log, s, direction, tmp_path)
    ax_measured, ax_applied = figures["force.png"].axes
    np.testing.assert_allclose(ax_measured.lines[0].get_ydata(),
                               [direction.exerted_force(th, f)
                                for th, f in zip(log["theta"], log["f_measured"], strict=True)])
    np.testing.assert_allclose(ax_applied.lines[0].get_ydata(),
                               [direction.exerted_force(th, f)
                                for th, f in zip(log["theta"], log["f_contact"], strict=True)])
    assert ax_measured.get_ylim() == ax_applied.get_ylim()


def test_timing_law_shows_the_applied_input(synthetic, tmp_path, figures):
    s, direction, log = synthetic
    plots._plot_timing_law(log, s, tmp_path)
    ax_v = figures["timing_law.png"].axes[2]
    np.testing.assert_array_equal(ax_v.lines[0].get_ydata(), log["timing_input"])
    del log["timing_input"]  # an older log: the reconstruction, labelled so
    plots._plot_timing_law(log, s, tmp_path)
    assert "no timing_input" in figures["timing_law.png"].axes[2].lines[0].get_label()


def test_stiffness_figure_for_a_varying_stiffness(setup, tmp_path, figures):
    """Fig. 5.9's k_e(t) panel (plot_run adds it when stiffness_amplitude > 0)."""
    _, direction = setup
    sv = load_scenario("varying_stiffness")
    log = synthetic_log(sv, direction)
    plots._plot_stiffness(log, sv, direction, tmp_path)
    ax_k, _ = figures["stiffness.png"].axes
    e = sv.environment
    expected = e.stiffness + e.stiffness_amplitude * np.sin(
        2 * np.pi * e.stiffness_frequency * log["t"])  # Fig. 5.9: 1000..1200 N/m
    np.testing.assert_allclose(ax_k.lines[0].get_ydata(), expected)


def test_path_figure_draws_the_ball_surface(tmp_path, figures):
    s = load_scenario("ball_zero_force")
    direction = ForceDirection(make_path(s.path), s.admittance.direction, s.admittance.axis)
    plots._plot_path(synthetic_log(s, direction), s, direction, tmp_path)
    ax = figures["path.png"].axes[0]
    (surface,) = [line for line in ax.lines if line.get_label() == "environment surface"]
    xy = np.column_stack([surface.get_xdata(), surface.get_ydata()])
    r = np.linalg.norm(xy - s.path.center, axis=1)
    e = s.environment
    theta = np.linspace(s.path.theta_min, s.path.theta_max, len(r))
    # the surface r + o + a sin(k theta): -2 mm offset, +-1 mm lobes (Sec. 5.2.2)
    expected = s.path.radius + e.surface_offset + e.radius_variation * np.sin(
        e.radius_variation_lobes * theta)
    np.testing.assert_allclose(r, expected, atol=1e-12)
    assert np.ptp(r) > 5e-4  # the lobes show


@pytest.mark.parametrize("panels", [("path", "force"), ("force", "measured")])
def test_run_grid_has_a_row_per_run(setup, tmp_path, figures, panels):
    s, direction = setup
    runs = [(f"k_e = {k:g} N/m", synthetic_log(s, direction, force=f, seed=i))
            for i, (k, f) in enumerate([(5e3, 9.0), (5e4, 10.0), (5e5, 11.0)])]
    out = plot_run_grid(runs, direction, 10.0, tmp_path / "grid.png", panels=panels)
    fig = figures["grid.png"]
    _assert_png(out, fig)
    axes = np.reshape(fig.axes, (len(runs), len(panels)))  # one row a run, a column a panel
    name = {"path": "path", "force": "applied force", "measured": "measured force"}
    force_limits = set()
    for row, (label, log) in enumerate(runs):
        for col, panel in enumerate(panels):
            ax = axes[row, col]
            assert ax.get_title() == f"{label}: {name[panel]}"
            if panel == "path":
                tool = [ln for ln in ax.lines if ln.get_label() == "tool $y$"]
                np.testing.assert_array_equal(tool[0].get_xdata(), log["y"][:, 0])
                np.testing.assert_array_equal(tool[0].get_ydata(), log["y"][:, 1])
                assert ax.get_xlabel() == "$y_1$ [m]" and ax.get_ylabel() == "$y_2$ [m]"
            else:
                key = "f_contact" if panel == "force" else "f_measured"
                (line,) = _lines(ax)
                np.testing.assert_allclose(line.get_ydata(),
                                           [direction.exerted_force(th, f) for th, f in
                                            zip(log["theta"], log[key], strict=True)])
                assert _hlines(ax) == [10.0]
                force_limits.add(ax.get_ylim())
    assert len(force_limits) == 1  # the force panels share their scale
    with pytest.raises(ValueError, match="panels"):
        plot_run_grid(runs, direction, 10.0, tmp_path / "x.png", panels=("torque",))


def test_logged_timing_input_is_the_applied_v():
    """The logged v_k moves the logged theta' as the timing law (2.15) says:
    theta'_{k+1} = theta'_k + period v_k (the double integrator's exact discretization)."""
    from mpfc_drake.simulate import simulate

    s = load_scenario("circle_force")
    log = simulate(s, duration=0.09).log
    period = s.controller.period
    v = log["timing_input"]
    assert np.abs(v).max() > 0.5  # the reference accelerates
    np.testing.assert_allclose(np.diff(log["theta_dot"]) / period, v[:-1], atol=1e-9)


def test_sweep_figure_averages_seeds_per_grid_point(tmp_path):
    from mpfc_drake.plots import plot_sweep_summary, sweep_figure
    from mpfc_drake.sweep import Results, RunSpec

    runs = [RunSpec(i, f"run{i}", {"k": k, "m": m}, seed, [])
            for i, (k, m, seed) in enumerate([(1e3, 1, 0), (1e3, 1, 1), (1e4, 1, 0),
                                              (1e4, 1, 1), (1e3, 2, 0), (1e3, 2, 1),
                                              (1e4, 2, 0), (1e4, 2, 1)])]
    results = Results(tmp_path, runs, ["k", "m"])
    values = [1.0, 3.0, 5.0, 5.0, 2.0, None, 7.0, 9.0]  # None: a failed run, left out
    for run, y in zip(runs, values, strict=True):
        results.rows[run.index] = ({"status": "ok", "f": y} if y is not None
                                   else {"status": "error", "f": 100.0})
    ax = sweep_figure(results, "f", "t").axes[0]
    lines = [ln for ln in ax.lines if ln.get_marker() == "o"]
    assert [list(ln.get_xdata()) for ln in lines] == [[1e3, 1e4], [1e3, 1e4]]
    assert [list(ln.get_ydata()) for ln in lines] == [[2.0, 5.0], [2.0, 8.0]]
    assert ax.get_xlabel() == "k" and "mean ± std" in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["m = 1", "m = 2"]
    out = plot_sweep_summary(results, "f", tmp_path / "summary.png", "t")
    assert out.read_bytes().startswith(PNG_MAGIC)


def test_save_figure_draws_the_pixels_of_savefig(synthetic, tmp_path, monkeypatch):
    # save_figure lays the figure out once and draws it once; savefig with the constrained
    # layout draws it twice. Same pixels, for every figure of a run and for a grid.
    from PIL import Image

    s, direction, log = synthetic
    runs = [("a", log), ("b", synthetic_log(s, direction, force=12.0, seed=1))]
    written = {}
    for how in ("savefig", "save_figure"):
        if how == "savefig":  # the figure's own engine, inside savefig
            monkeypatch.setattr(plots, "save_figure",
                                lambda fig, path: fig.savefig(path, dpi=plots.DPI) or path)
        else:
            monkeypatch.undo()
        out = tmp_path / how
        written[how] = plot_run(log, s, direction, out) + [
            plot_run_grid(runs, direction, 10.0, out / "grid.png")]
    for a, b in zip(written["savefig"], written["save_figure"], strict=True):
        pixels_a, pixels_b = np.asarray(Image.open(a)), np.asarray(Image.open(b))
        assert pixels_a.shape == pixels_b.shape, a.name
        assert np.array_equal(pixels_a, pixels_b), a.name


def test_save_figure_draws_once(tmp_path, monkeypatch):
    """save_figure runs the layout engine and then removes it: savefig draws the figure once
    (a PlaceHolderLayoutEngine, what set_layout_engine("none") leaves, costs a second draw
    without rendering)."""
    from matplotlib.figure import Figure

    fig, axes = plots._figure(2)
    for ax in axes:
        ax.plot([0.0, 1.0], [1.0, 0.0], label="line")
        ax.legend(loc="best")
    draws = []
    original = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda self, r: draws.append(1) or original(self, r))
    path = plots.save_figure(fig, tmp_path / "f.png")
    assert path.read_bytes().startswith(PNG_MAGIC) and len(draws) == 1
    assert fig.get_layout_engine() is None
