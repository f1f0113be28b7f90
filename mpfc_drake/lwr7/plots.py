"""PNG figure of one seven-joint run: 3-D path views and the force against the normal.

From a log dict (lwr7/log.py) with ``t`` (T,) [s], ``q`` (T, 7) [rad], ``y`` (T, 3) [m] and
``f_contact`` (T, 3) [N], base frame:

- top row: the path p(theta) (blue), the tool trace y (orange) and the contact force
  f_contact as arrows at the tool (red, subsampled, ``arrow_m_per_N`` long per newton) in
  a 3-D view, seen from above (x-y) and from the side (x-z);
- bottom row: |f_contact| over time, and the angle between f_contact and the surface's
  outward normal at the tool (the criterion "within 3 degrees of the surface normal"),
  drawn only where |f_contact| exceeds ``contact_threshold_N``.

Drawn on matplotlib's Agg canvas directly, as mpfc_drake/plots/run.py (no pyplot, no
display).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mpfc_drake.lwr7.paths import Path3D
from mpfc_drake.lwr7.surfaces import Ball, Table
from mpfc_drake.plots.run import DPI, save_figure

REQUIRED = {"t": 1, "q": 2, "y": 2, "f_contact": 2}  # field -> number of dimensions


def check_log(log: dict) -> int:
    """The number of samples T of a log with t (T,), q (T, n), y (T, 3), f_contact (T, 3);
    a ValueError naming the field otherwise."""
    for key, ndim in REQUIRED.items():
        if key not in log:
            raise ValueError(f"log: missing field {key!r} (needs {', '.join(REQUIRED)})")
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


def force_angle_to_normal_deg(y: np.ndarray, f: np.ndarray, surface: Ball | Table | None,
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


def _views(fig: Figure, spec):
    ax3 = fig.add_subplot(spec[0, 0], projection="3d")
    return ax3, fig.add_subplot(spec[0, 1]), fig.add_subplot(spec[0, 2])


def _equal_3d(ax, points: np.ndarray) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) + 1e-3
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)


def plot_lwr7_run(log: dict, path: Path3D, surface: Ball | Table | None, out: Path,
                  title: str = "lwr7 run", arrows: int = 16, arrow_m_per_N: float = 0.005,
                  contact_threshold_N: float = 0.1) -> Path:
    """Write the figure of the module docstring to ``out`` (a .png) and return its path."""
    T = check_log(log)
    t, y, f = (np.asarray(log[k], dtype=float) for k in ("t", "y", "f_contact"))
    p = path.sample(400)
    idx = np.unique(np.linspace(0, T - 1, min(arrows, T)).round().astype(int))
    tips = y[idx] + arrow_m_per_N * f[idx]

    fig = Figure(figsize=(13.0, 7.5), layout="constrained", dpi=DPI)
    FigureCanvasAgg(fig)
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
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    if surface is None or not np.any(np.isfinite(angle)):
        ax_a.set_title("no contact", fontsize="medium")
    fig.suptitle(title)
    return save_figure(fig, out)  # laid out once, never half-written


def plot_lwr7_criteria(t: np.ndarray, path_error_m: np.ndarray, normal_force_N: np.ndarray,
                       desired_force_N: float, ratios: dict[str, np.ndarray], out: Path,
                       title: str = "lwr7 run", path_error_after_s: float = 0.2,
                       force_band: float = 0.02) -> Path:
    """The run's criteria over time, a PNG at ``out``: the path error [m] (log scale,
    the 1e-5 m line, after ``path_error_after_s``), the force along the surface normal [N]
    against F_d +- ``force_band`` (0 F_d: no band), and the joints' worst limit ratios
    (``ratios``: name -> (T,), 1 = at the limit)."""
    t = np.asarray(t, dtype=float)
    fig = Figure(figsize=(13.0, 7.5), layout="constrained", dpi=DPI)
    FigureCanvasAgg(fig)
    ax_e, ax_f, ax_r = (fig.add_subplot(3, 1, i) for i in (1, 2, 3))
    after = t >= path_error_after_s
    err = np.maximum(np.asarray(path_error_m, dtype=float), 1e-12)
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
    fn = np.asarray(normal_force_N, dtype=float)
    ax_f.set_ylim(min(0.0, float(fn.min())) - 0.1,
                  max(1.1 * desired_force_N, float(fn.max())) + 0.1)
    ax_f.set_ylabel("normal force [N]")
    for name, r in ratios.items():
        ax_r.plot(t, r, label=name)
    ax_r.axhline(1.0, color="tab:red", linestyle="--", linewidth=1.0, label="limit")
    ax_r.set_ylabel("worst joint / limit")
    ax_r.set_xlabel("t [s]")
    for ax in (ax_e, ax_f, ax_r):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle(title)
    return save_figure(fig, out)  # laid out once, never half-written
