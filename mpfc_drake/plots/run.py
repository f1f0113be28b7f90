"""PNG figures of one run in the style of the thesis's Fig. 5.2 / 5.4 (and overlays, Fig. 5.6),
of a planar task (a curve in the arm's plane) or of a task in space (3-D y and f).

Figures are drawn on matplotlib's Agg canvas directly (no pyplot, no display, no global
backend switch), so plotting is safe in headless runs and inside other programs.
All inputs are a run's log (mpfc_drake/log.py), SI units.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path as FsPath

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import Scenario
from mpfc_drake.metrics import (
    exerted_force,
    force_angle_to_normal_deg,
    path_error,
    task_measures,
    worst_joint,
)
from mpfc_drake.out_dir import write_atomically
from mpfc_drake.plots.names import RUN_FIGURES, SPACE_FIGURES, run_figure_names

DPI = 120
BOUND_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}


def _canvas(size: tuple[float, float]) -> Figure:
    """An empty figure of ``size`` [in] on the Agg canvas, at DPI, laid out by the
    constrained layout (computed at the saved dpi)."""
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _figure(rows: int, cols: int = 1, size=(7.0, 2.4)) -> tuple[Figure, np.ndarray]:
    """A figure of rows x cols axes, ``size`` [in] a row."""
    fig = _canvas((size[0], size[1] * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    return fig, axes


def save_figure(fig: Figure, path: str | os.PathLike) -> FsPath:
    """Write ``fig`` as a PNG at DPI, laid out once by its layout engine and drawn once,
    through a part file renamed into place (never a half-written figure).

    ``savefig`` with a layout engine draws the whole figure without rendering to lay it out,
    then draws it again to render it; here the engine runs alone (the constrained layout's
    passes over the axes' extents, at the figure's dpi = DPI as in savefig), is then removed,
    and the figure is drawn once: the same pixels, one draw fewer."""
    path = FsPath(path)
    engine = fig.get_layout_engine()
    if engine is not None and fig.axes:
        engine.execute(fig)
        # No engine at all: "none" would leave a PlaceHolderLayoutEngine, for which savefig
        # still draws the figure once without rendering before rendering it.
        with matplotlib.rc_context({"figure.autolayout": False,
                                    "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)
    return write_atomically(path, lambda f: fig.savefig(f, dpi=DPI, format="png"))


def _save(fig: Figure, scenario: Scenario, title: str, out_dir: FsPath, name: str) -> FsPath:
    fig.suptitle(f"{scenario.name}: {title}")
    return save_figure(fig, out_dir / name)


def _save_at(fig: Figure, out_path: str | os.PathLike) -> FsPath:
    """save_figure at ``out_path``, its folder made first."""
    out = FsPath(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out)


def _finish(ax, title: str | None = None, fontsize: str = "small", **grid) -> None:
    """An axes' title (when given), its grid and its legend."""
    if title is not None:
        ax.set_title(title)
    ax.grid(True, alpha=0.3, **grid)
    ax.legend(loc="best", fontsize=fontsize)


def _force_axes(ax, desired_force: float | None, label: str,
                ylabel: str = "force along d [N]") -> None:
    """A force against t: F_d dashed (none when None; ``label``'s {} the value [N]) and the
    axes' labels."""
    if desired_force is not None:
        ax.axhline(desired_force, color="k", linestyle="--", linewidth=1.0,
                   label=label.format(desired_force))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)


def _same_ylim(axes) -> None:
    """One y range over ``axes`` (their union), to compare them."""
    lo = min(ax.get_ylim()[0] for ax in axes)
    hi = max(ax.get_ylim()[1] for ax in axes)
    for ax in axes:
        ax.set_ylim(lo, hi)


def _path_lines(ax, nominal: np.ndarray, updated: np.ndarray, y: np.ndarray,
                updated_label: str) -> None:
    """The nominal path, the updated path p~ dashed and the tool in path-plane coordinates."""
    ax.plot(nominal[:, 0], nominal[:, 1], color="tab:blue", linewidth=1.2,
            label=r"path $p(\theta)$")
    ax.plot(updated[:, 0], updated[:, 1], "k--", linewidth=1.2, label=updated_label)
    ax.plot(y[:, 0], y[:, 1], color="tab:orange", linewidth=1.0, label="tool $y$")
    ax.set_xlabel("$y_1$ [m]")
    ax.set_ylabel("$y_2$ [m]")


def _with_bounds(ax, t, series: Sequence[tuple[np.ndarray, str]], ylabel: str,
                 bounds: Sequence[float] | None = None, xlabel: str | None = "t [s]") -> None:
    """One subplot: signals against t, their [lower, upper] bounds dashed, a legend."""
    for i, (y, label) in enumerate(series):
        ax.plot(t, y, label=label, linewidth=1.4 if i == 0 else 1.0,
                linestyle="-" if i == 0 else ":")
    if bounds is not None:
        lo, hi = bounds
        ax.axhline(lo, label="bounds", **BOUND_STYLE)
        ax.axhline(hi, **BOUND_STYLE)
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    _finish(ax)


def _arm_points(robot, q: np.ndarray) -> np.ndarray:
    """Joint 2 (origin), joint 4 and the tool tip in path-plane coordinates [m], 3 x 2."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    j4 = robot.data.oMi[2].translation - robot.origin
    return np.array([[0.0, 0.0], [j4[0], j4[2]], robot.tool_position(q)])


def environment_surface(scenario: Scenario, path, count: int = 400):
    """The surface the tool presses on, p + side n o(theta) (systems/environment.py), as
    (count, 2) path-plane points [m]; None without an environment."""
    if scenario.environment.kind == "none":
        return None
    from mpfc_drake.systems.environment import PathWall

    theta = np.linspace(path.theta_min, path.theta_max, count)
    o = np.array([PathWall.surface_offset(float(th), scenario.environment)
                  for th in theta])[:, None]
    return path.position(theta) + scenario.environment.side * path.normal(theta) * o


def _plot_path(log, scenario, direction, out_dir) -> FsPath:
    from mpfc_drake.task import make_task

    nominal = direction.path.sample()
    updated = direction.updated_path(log["theta"], log["gamma"])
    y = log["y"]
    fig, (ax_arm, ax_zoom) = _figure(1, 2, size=(11.0, 5.0))
    robot = make_task(scenario).robot
    surface = environment_surface(scenario, direction.path)
    for ax in (ax_arm, ax_zoom):
        if surface is not None:
            ax.plot(surface[:, 0], surface[:, 1], color="tab:brown", linewidth=2.4, alpha=0.45,
                    label="environment surface")
        _path_lines(ax, nominal, updated, y, r"updated path $\tilde p(\theta,\gamma)$")
        ax.plot(*y[0], "o", color="tab:green", markersize=5, label="start")
        ax.plot(*y[-1], "s", color="tab:red", markersize=5, label="end")
        ax.grid(True, alpha=0.3)
    ax_arm.set_aspect("equal", adjustable="datalim")
    ax_zoom.set_aspect("equal", adjustable="box")
    for q, color, label in ((log["q"][0], "0.55", "arm at start"),
                            (log["q"][-1], "0.2", "arm at end")):
        pts = _arm_points(robot, q)
        ax_arm.plot(pts[:, 0], pts[:, 1], "-o", color=color, linewidth=3, markersize=6,
                    alpha=0.8, label=label)
    ax_arm.set_title("arm and path")
    ax_arm.legend(loc="best", fontsize="small")
    ax_zoom.set_title("close-up of the run")
    ax_zoom.legend(loc="best", fontsize="small")
    both = np.vstack([updated, y])  # the part of the path the run covered
    lo, hi = both.min(axis=0), both.max(axis=0)
    half = 0.55 * max(float(np.max(hi - lo)), 2e-3)  # a square window, 10 % margin
    mid = 0.5 * (lo + hi)
    ax_zoom.set_xlim(mid[0] - half, mid[0] + half)
    ax_zoom.set_ylim(mid[1] - half, mid[1] + half)
    for axis in (ax_zoom.xaxis, ax_zoom.yaxis):
        axis.set_major_locator(MaxNLocator(5))
    return _save(fig, scenario, "Cartesian path", out_dir, "path.png")


def _force_panel(ax, t, force, scenario, label: str, title: str, **style) -> None:
    a = scenario.admittance
    ax.plot(t, force, label=label, **style)
    _force_axes(ax, a.desired_force, "desired $F_d$ = {:g} N",
                f"force along d ({a.direction}) [N]")
    _finish(ax, title)


def _plot_force(log, scenario, direction, out_dir) -> FsPath:
    """Figs. 5.11/5.12: the measured (sensor) force and the applied (contact) force in
    separate panels, so sensor noise does not hide the applied force."""
    fig, (ax_m, ax_a) = _figure(1, 2, size=(11.0, 3.4))
    t = log["t"]
    fs = scenario.force_sensor
    _force_panel(ax_m, t, exerted_force(log, direction, "f_measured"), scenario,
                 "measured $f$ (sensor, sampled)",
                 f"measured (noise std {fs.noise_std:g} N, delay {fs.delay_steps} periods)",
                 color="tab:orange", linewidth=0.9)
    _force_panel(ax_a, t, exerted_force(log, direction), scenario, "applied $f$ (contact)",
                 "applied", color="tab:blue", linewidth=1.4)
    _same_ylim((ax_m, ax_a))
    return _save(fig, scenario, "force", out_dir, "force.png")


def _plot_stiffness(log, scenario, direction, out_dir) -> FsPath:
    """Fig. 5.9: the environment's stiffness k_e(t) (left) beside the applied force (right)."""
    from mpfc_drake.systems.environment import ContactLaw

    law = ContactLaw(scenario.environment)
    t = log["t"]
    k = np.array([law.stiffness(float(ti)) for ti in t])
    fig, (ax_k, ax_f) = _figure(1, 2, size=(11.0, 3.4))
    ax_k.plot(t, k, color="tab:purple", linewidth=1.4, label="$k_e(t)$")
    if scenario.assumed_stiffness is not None:
        ax_k.axhline(scenario.assumed_stiffness, color="k", linestyle=":", linewidth=1.0,
                     label=rf"assumed $\hat k_e$ = {scenario.assumed_stiffness:g} N/m")
    ax_k.set_xlabel("t [s]")
    ax_k.set_ylabel("$k_e$ [N/m]")
    _finish(ax_k, "environment stiffness")
    _force_panel(ax_f, t, exerted_force(log, direction), scenario, "applied $f$ (contact)",
                 "contact force", color="tab:blue", linewidth=1.4)
    return _save(fig, scenario, "varying stiffness", out_dir, "stiffness.png")


def _plot_torques(log, scenario, out_dir) -> FsPath:
    ub = scenario.controller.u_bound
    fig, axes = _figure(2)
    for i, (ax, joint) in enumerate(zip(axes, (2, 4), strict=True)):
        _with_bounds(ax, log["t"], [(log["u"][:, i], f"$u_{joint}$")], f"$u_{joint}$ [N m]",
                     (-ub[i], ub[i]), xlabel="t [s]" if i == 1 else None)
    return _save(fig, scenario, "joint torques (without gravity)", out_dir, "torques.png")


def _plot_timing_law(log, scenario, out_dir) -> FsPath:
    """Figs. 5.2e/f, 5.4i-k: theta, theta' and the applied timing-law input v (the log's
    timing_input; logs without it fall back to d theta'/dt, labelled so)."""
    c = scenario.controller
    t, theta_dot = log["t"], log["theta_dot"]
    v = np.asarray(log.get("timing_input", np.full(len(t), np.nan)), dtype=float)
    v_label = "$v$ (applied)"
    if not np.any(np.isfinite(v)):
        v = np.gradient(theta_dot, t) if len(t) > 1 else np.zeros_like(theta_dot)
        v_label = r"$v \approx d\dot\theta/dt$ (no timing_input logged)"
    fig, axes = _figure(3)
    _with_bounds(axes[0], t, [(log["theta"], r"$\theta$")], r"$\theta$ [1]",
                 scenario.path.parameter_range(), xlabel=None)
    _with_bounds(axes[1], t, [(theta_dot, r"$\dot\theta$")], r"$\dot\theta$ [1/s]",
                 c.theta_dot_bounds, xlabel=None)
    _with_bounds(axes[2], t, [(v, v_label)], r"$v$ [1/s$^2$]", c.theta_ddot_bounds)
    return _save(fig, scenario, "timing law", out_dir, "timing_law.png")


def _plot_joints(log, scenario, out_dir) -> FsPath:
    c = scenario.controller
    t = log["t"]
    fig, axes = _figure(2, 2, size=(5.5, 2.8))
    for i, joint in enumerate((2, 4)):
        _with_bounds(axes[i], t, [(log["q"][:, i], f"$q_{joint}$")], f"$q_{joint}$ [rad]",
                     (-c.q_bound[i], c.q_bound[i]), xlabel=None)
        _with_bounds(axes[2 + i], t, [(log["v"][:, i], f"$\\dot q_{joint}$ (true)"),
                                      (log["v_est"][:, i], f"$\\dot q_{joint}$ (estimate)")],
                     f"$\\dot q_{joint}$ [rad/s]", (-c.v_bound[i], c.v_bound[i]))
    return _save(fig, scenario, "joint positions and velocities", out_dir, "joints.png")


def _plot_computation_time(log, scenario, out_dir) -> FsPath:
    """Update time per step (Fig. 5.2), rti's feedback phase, and the period. The first
    update is a cold start (iterated to convergence): its time is given in the legend and
    the axis is scaled to the others."""
    period_ms = 1e3 * scenario.controller.period
    t, update = log["t"], 1e3 * log["solve_time"]
    fig, (ax,) = _figure(1, size=(7.0, 3.2))
    ax.plot(t[1:], update[1:], color="tab:blue", linewidth=1.0,
            label=f"controller update (median {np.median(update[1:]):.2f} ms; "
                  f"first, cold: {update[0]:.1f} ms)" if len(t) > 1 else "controller update")
    feedback = 1e3 * log.get("feedback_time", np.full(len(t), np.nan))
    if np.any(np.isfinite(feedback[1:]) & (feedback[1:] > 0)):
        ax.plot(t[1:], feedback[1:], color="tab:orange", linewidth=0.8,
                label="RTI feedback phase")
    ax.axhline(period_ms, color="k", linestyle="--", linewidth=1.0,
               label=rf"sampling period $\delta$ = {period_ms:g} ms")
    if len(t) > 2:
        ax.set_ylim(0.0, max(1.2 * period_ms, 1.2 * float(np.percentile(update[1:], 99))))
    else:
        ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("computation time [ms]")
    _finish(ax)
    return _save(fig, scenario, "computation time per step", out_dir, "computation_time.png")


def _plot_path_error(log, scenario, direction, out_dir) -> FsPath:
    err = path_error(log, direction)
    fig, (ax,) = _figure(1, size=(7.0, 3.2))
    positive = err > 0  # a log scale cannot show exact zeros
    ax.semilogy(log["t"][positive], err[positive], color="tab:blue", linewidth=1.0,
                label=r"$\|y - \tilde p(\theta,\gamma)\|$")
    if positive.any():  # keep a first exact sample (1e-16 m) from squashing the scale
        ax.set_ylim(bottom=max(float(err[positive].min()), 1e-5 * float(err.max())))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("path error [m]")
    _finish(ax, which="both")
    return _save(fig, scenario, "path-following error", out_dir, "path_error.png")


# -- a task in space (3-D y and f, base frame) -----------------------------------------

SPACE_LOG = {"t": 1, "q": 2, "y": 2, "f_contact": 2}  # field -> number of dimensions


def check_log(log: dict) -> int:
    """The number of samples T of a 3-D task's log: t (T,), q (T, n), y (T, 3), f_contact
    (T, 3); a ValueError naming the field otherwise."""
    for key, ndim in SPACE_LOG.items():
        if key not in log:
            raise ValueError(f"log: missing field {key!r} (needs {', '.join(SPACE_LOG)})")
        if np.ndim(log[key]) != ndim:
            raise ValueError(f"log.{key}: must have {ndim} dimension(s), got shape "
                             f"{np.shape(log[key])}")
    T = len(log["t"])
    for key in ("y", "f_contact"):
        if np.shape(log[key]) != (T, 3):
            raise ValueError(f"log.{key}: must have shape (T, 3) = ({T}, 3), got "
                             f"{np.shape(log[key])}")
    if len(log["q"]) != T:
        raise ValueError(f"log.q: must have {T} rows like log.t, got {len(log['q'])}")
    return T


def _views(fig: Figure, spec):
    ax3 = fig.add_subplot(spec[0, 0], projection="3d")
    return ax3, fig.add_subplot(spec[0, 1]), fig.add_subplot(spec[0, 2])


def _equal_3d(ax, points: np.ndarray) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) + 1e-3
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)


def plot_lwr7_run(log: dict, path, surface, out: FsPath,
                  title: str = "lwr7 run", arrows: int = 16, arrow_m_per_N: float = 0.005,
                  contact_threshold_N: float = 0.1) -> FsPath:
    """lwr7.png of a 3-D task at ``out``, from a log with ``t`` (T,) [s], ``q`` (T, n) [rad],
    ``y`` (T, 3) [m] and ``f_contact`` (T, 3) [N], base frame: top, the path p(theta)
    (blue), the tool trace y (orange) and the contact force as arrows at the tool (red,
    subsampled, ``arrow_m_per_N`` long per newton) in a 3-D view, from above (x-y) and from
    the side (x-z); bottom, |f_contact| over time and the angle between f_contact and the
    surface's outward normal at the tool (the criterion "within 3 degrees of the surface
    normal"), drawn only where |f_contact| exceeds ``contact_threshold_N``."""
    T = check_log(log)
    t, y, f = (np.asarray(log[k], dtype=float) for k in ("t", "y", "f_contact"))
    p = path.sample(400)
    idx = np.unique(np.linspace(0, T - 1, min(arrows, T)).round().astype(int))
    tips = y[idx] + arrow_m_per_N * f[idx]

    fig = _canvas((13.0, 7.5))
    spec = fig.add_gridspec(2, 3, height_ratios=[1.4, 1.0], width_ratios=[1.3, 1.0, 1.0])
    ax3, top, side = _views(fig, spec)
    ax3.plot(*p.T, color="tab:blue", linewidth=1.5, label="path p(theta)")
    ax3.plot(*y.T, color="tab:orange", linewidth=1.2, label="tool y")
    ax3.quiver(*y[idx].T, *(tips - y[idx]).T, color="tab:red", linewidth=1.0,
               arrow_length_ratio=0.2, label="f_contact")
    ax3.scatter(*y[0], color="k", s=12, label="start")
    _equal_3d(ax3, np.vstack([p, y, tips]))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.legend(loc="upper left", fontsize="small")
    for ax, (i, j), name in ((top, (0, 1), "top (x-y)"), (side, (0, 2), "side (x-z)")):
        ax.plot(p[:, i], p[:, j], color="tab:blue", linewidth=1.5, marker="o", markersize=3,
                markevery=[0, len(p) - 1])  # the ends: a line seen end-on stays visible
        ax.plot(y[:, i], y[:, j], color="tab:orange", linewidth=1.2)
        ax.plot(tips[:, i], tips[:, j], linestyle="none")  # the arrows inside the limits
        ax.quiver(y[idx, i], y[idx, j], tips[:, i] - y[idx, i], tips[:, j] - y[idx, j],
                  color="tab:red", angles="xy", scale_units="xy", scale=1.0, width=0.004)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.set_title(name, fontsize="medium")
        ax.grid(True, alpha=0.3)

    size = np.linalg.norm(f, axis=1)
    ax_f = fig.add_subplot(spec[1, 0:2])
    ax_f.plot(t, size, color="tab:red", label="|f_contact|")
    ax_f.set_ylabel("force [N]")
    ax_a = fig.add_subplot(spec[1, 2])
    angle = force_angle_to_normal_deg(y, f, surface, contact_threshold_N)
    ax_a.plot(t, angle, color="tab:purple")
    ax_a.axhline(3.0, color="tab:red", linestyle="--", linewidth=1.0, label="3 deg")
    ax_a.set_ylabel("angle f to normal [deg]")
    finite = angle[np.isfinite(angle)]
    ax_a.set_ylim(-0.2, max(5.0, float(finite.max()) + 1.0) if finite.size else 5.0)
    for ax in (ax_f, ax_a):
        ax.set_xlabel("t [s]")
        _finish(ax)
    if surface is None or not np.any(np.isfinite(angle)):
        ax_a.set_title("no contact", fontsize="medium")
    fig.suptitle(title)
    return save_figure(fig, out)  # laid out once, never half-written


def _plot_space_criteria(log, scenario, task, out_dir, path_error_after_s: float = 0.2,
                         force_band: float = 0.02) -> FsPath:
    """lwr7_criteria.png, the run's criteria over time as the task's hooks measure them
    (metrics.task_measures): the path error [m] (log scale, the 1e-5 m line, after
    ``path_error_after_s``), the force along the surface normal [N] against F_d +-
    ``force_band`` (no band without a force law), and the joints' worst limit ratios (1 =
    at the limit)."""
    measures = task_measures(scenario, task)
    path = measures.path_error(log)
    path_error_m, reference = path.error, path.reference
    normal_force_N = measures.pressing_force(log)
    desired_force_N = measures.desired_force_N
    ratios = worst_joint(log, measures.joint_ratios(log))
    t = np.asarray(log["t"], dtype=float)
    fig = _canvas((13.0, 7.5))
    ax_e, ax_f, ax_r = (fig.add_subplot(3, 1, i) for i in (1, 2, 3))
    after = t >= path_error_after_s
    err = np.maximum(path_error_m, 1e-12)
    if after.any():
        ax_e.semilogy(t[after], err[after], color="tab:blue", label="path error")
    else:
        ax_e.set_yscale("log")
        ax_e.set_ylim(1e-9, 1e-3)
        ax_e.set_title(f"no sample after {path_error_after_s:g} s", fontsize="medium")
    ax_e.axhline(1e-5, color="tab:red", linestyle="--", linewidth=1.0, label="1e-5 m")
    ax_e.set_ylabel("path error [m]")
    ax_f.plot(t, normal_force_N, color="tab:red", label="f . N (on the tool)")
    if desired_force_N > 0.0:
        for s in (1 - force_band, 1 + force_band):
            ax_f.axhline(s * desired_force_N, color="k", linestyle=":", linewidth=1.0)
        ax_f.axhline(desired_force_N, color="k", linewidth=0.8,
                     label=f"F_d +- {100 * force_band:g} %")
    ax_f.set_ylim(min(0.0, float(normal_force_N.min())) - 0.1,
                  max(1.1 * desired_force_N, float(normal_force_N.max())) + 0.1)
    ax_f.set_ylabel("normal force [N]")
    for name, r in ratios.items():
        ax_r.plot(t, r, label=name)
    ax_r.axhline(1.0, color="tab:red", linestyle="--", linewidth=1.0, label="limit")
    ax_r.set_ylabel("worst joint / limit")
    ax_r.set_xlabel("t [s]")
    for ax in (ax_e, ax_f, ax_r):
        _finish(ax)
    return _save(fig, scenario, f"path error against {reference}", out_dir, "lwr7_criteria.png")


def _plot_space_run(log, scenario, task, out_dir) -> FsPath:
    return plot_lwr7_run(log, task.path, task.surface, out_dir / "lwr7.png", title=scenario.name)


def _of_the_log(draw: Callable[..., FsPath]) -> Callable[..., FsPath]:
    """A figure of the log and scenario alone as one of (log, scenario, task, out_dir)."""
    return lambda log, scenario, task, out_dir: draw(log, scenario, out_dir)


_RUN_FIGURES: dict[str, Callable[..., FsPath]] = {  # the names of plots/names.py
    "path": _plot_path,
    "force": _plot_force,
    "stiffness": _plot_stiffness,
    "torques": _of_the_log(_plot_torques),
    "timing_law": _of_the_log(_plot_timing_law),
    "joints": _of_the_log(_plot_joints),
    "computation_time": _of_the_log(_plot_computation_time),
    "path_error": _plot_path_error,
    "lwr7": _plot_space_run,
    "lwr7_criteria": _plot_space_criteria,
}


assert tuple(_RUN_FIGURES) == RUN_FIGURES + SPACE_FIGURES


def plot_run(log: dict, scenario: Scenario, direction: ForceDirection,
             out_dir: str | os.PathLike, names: Sequence[str] | None = None) -> list[FsPath]:
    """Write a run's figures into ``out_dir`` and return their paths.

    A 3-D task (``direction``: the task, task.py's Lwr7Task): lwr7.png (the 3-D path views, the
    force and its angle to the normal) and lwr7_criteria.png (path error, normal force
    against F_d, joint limit ratios). A planar task (``direction``: its ForceDirection):
    path.png (nominal path, updated path dashed, tool trajectory, arm at start and end, the
    environment's surface), force.png (measured | applied, only with an environment),
    stiffness.png (k_e(t) | force, only with a time-varying stiffness), torques.png,
    timing_law.png, joints.png, computation_time.png, path_error.png. ``names``: only these
    of them (file names without .png; default all of plots/names.py's ``run_figure_names``), e.g. to
    draw a run's figures in several processes.
    """
    drawn = run_figure_names(scenario)
    if names is not None:
        unknown = [n for n in names if n not in drawn]
        if unknown:
            raise ValueError(f"names: {unknown} not among this scenario's figures; allowed "
                             + ", ".join(drawn))
        drawn = [n for n in drawn if n in names]
    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [_RUN_FIGURES[name](log, scenario, direction, out) for name in drawn]


DirectionOf = (ForceDirection | Mapping[str, ForceDirection]
               | Callable[[str], ForceDirection])


def _direction_lookup(direction_of: DirectionOf) -> Callable[[str], ForceDirection]:
    if isinstance(direction_of, ForceDirection):
        def lookup(_label, d=direction_of):
            return d
        return lookup
    if isinstance(direction_of, Mapping):
        return direction_of.__getitem__
    return direction_of


def plot_force_comparison(
        runs: Sequence[tuple[str, dict]],
        direction_of: DirectionOf,
        desired_force: float | None,
        out_path: str | os.PathLike,
        key: str = "f_contact",
        title: str = "force comparison") -> FsPath:
    """Overlay the exerted force of several runs against time (e.g. the stiffness sweep of
    Fig. 5.6). ``runs`` are (label, log) pairs; ``direction_of`` is one ForceDirection shared
    by all runs, or a mapping / function from a run's label to its direction. ``key`` picks
    the force in the log ('f_contact' exerted, 'f_measured' sensed)."""
    lookup = _direction_lookup(direction_of)
    fig, (ax,) = _figure(1, size=(7.0, 3.6))
    for label, log in runs:
        ax.plot(log["t"], exerted_force(log, lookup(label), key), linewidth=1.2, label=label)
    _force_axes(ax, desired_force, "desired {:g} N")
    _finish(ax, title)
    return _save_at(fig, out_path)


def plot_run_grid(
        runs: Sequence[tuple[str, dict]],
        direction_of: DirectionOf,
        desired_force: float | None,
        out_path: str | os.PathLike,
        panels: Sequence[str] = ("path", "force"),
        title: str = "comparison") -> FsPath:
    """One row per run, one column per panel, as in the thesis's Fig. 5.6 (left: Cartesian
    path, right: the applied force, one row per stiffness) and Fig. 5.10 (the force, one
    row per delay). Panels: 'path' (nominal path, updated path p~(theta, gamma) dashed and
    the tool, zoomed on the run), 'force' (applied force along d, F_d dashed), 'measured'
    (the sensor's force). Force panels share their y axis."""
    unknown = set(panels) - {"path", "force", "measured"}
    if unknown:
        raise ValueError(f"panels: unknown {sorted(unknown)}; allowed path, force, measured")
    lookup = _direction_lookup(direction_of)
    fig, axes = _figure(len(runs), len(panels), size=(5.2 * len(panels), 2.6))
    axes = axes.reshape(len(runs), len(panels))
    force_axes = []
    for row, (label, log) in enumerate(runs):
        direction = lookup(label)
        for col, panel in enumerate(panels):
            ax = axes[row, col]
            if panel == "path":
                theta = log["theta"]
                nominal = direction.path.position(np.linspace(theta.min(), theta.max(), 200))
                _path_lines(ax, nominal, direction.updated_path(theta, log["gamma"]), log["y"],
                            r"updated $\tilde p(\theta,\gamma)$")
                ax.set_aspect("equal", adjustable="datalim")
            else:
                key = "f_contact" if panel == "force" else "f_measured"
                ax.plot(log["t"], exerted_force(log, direction, key), linewidth=1.2,
                        color="tab:blue" if panel == "force" else "tab:orange",
                        label="applied $f$" if panel == "force" else "measured $f$")
                _force_axes(ax, desired_force, "$F_d$ = {:g} N")
                force_axes.append(ax)
            name = {"path": "path", "force": "applied force", "measured": "measured force"}
            ax.set_title(f"{label}: {name[panel]}", fontsize="medium")
            _finish(ax, fontsize="x-small")
    if force_axes:
        _same_ylim(force_axes)
    fig.suptitle(title)
    return _save_at(fig, out_path)
