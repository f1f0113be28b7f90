"""Figures in the style of thesis Figs. 6.5 and 6.6 for 2-D (position, velocity) problems."""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from pydrake.geometry.optimization import HPolyhedron  # noqa: E402

from mpfc_drake.safety import polytopes as pt  # noqa: E402
from mpfc_drake.safety.inevitable import InevitableResult, LinearSafetyProblem  # noqa: E402

AXIS_LABELS = ("position [m]", "velocity [m/s]")
#: The fill of each kind of set in the figures.
OBSTACLE = dict(facecolor="#dbe9f6", edgecolor="#4a7fb5", hatch="//", label="S")
DIFFERENCE = dict(facecolor="0.6", alpha=0.25, edgecolor="0.4")
RECURSION = dict(facecolor="tab:blue", alpha=0.45, edgecolor="navy")
HULL = dict(facecolor="tab:red", alpha=0.4, edgecolor="darkred")
SAFE = dict(facecolor="tab:green", alpha=0.3, edgecolor="darkgreen")
EXACT = dict(facecolor="tab:red", alpha=0.35, edgecolor="none")
MISSED = dict(facecolor="tab:orange", alpha=0.8, edgecolor="darkorange")


def _fill(ax: Axes, poly: HPolyhedron, **style) -> None:
    if poly.IsEmpty() or not poly.IsBounded():
        return
    v = pt.polygon(poly)
    ax.fill(v[:, 0], v[:, 1], **style)


def _fill_all(ax: Axes, polys, label: str, style: dict) -> None:
    """Fill each of ``polys`` in ``style``; the legend names the first ``label``."""
    for i, poly in enumerate(polys):
        _fill(ax, poly, **style, label=label if i == 0 else None)


def plot_recursion(ax: Axes, problem: LinearSafetyProblem, result: InevitableResult) -> None:
    """Fig. 6.5: obstacle ``S``, the sets ``X^{k-1} ~ BU`` (gray) and ``X^k`` (blue)."""
    _fill(ax, problem.obstacle, **OBSTACLE)
    for k, (xk, diff) in enumerate(zip(result.sets, result.differences, strict=True)):
        _fill(ax, pt.intersection(diff, problem.state_set), **DIFFERENCE,
              label="$X^{k-1} \\sim BU$" if k == 0 else None)
        _fill(ax, xk, **RECURSION, label="$X^k$" if k == 0 else None)
    _frame(ax, problem)


def plot_hull(ax: Axes, problem: LinearSafetyProblem, result: InevitableResult) -> None:
    """Fig. 6.6: convex hull of the inevitable set next to the obstacle."""
    _fill(ax, problem.obstacle, **OBSTACLE)
    if result.hull is not None:
        _fill(ax, result.hull, **HULL, label="conv($\\cup_k X^k$)")
    _frame(ax, problem)


def _frame(ax: Axes, problem: LinearSafetyProblem) -> None:
    lo, hi = problem.x_lower, problem.x_upper
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1] * 1.05, hi[1] * 1.05)
    ax.set_xlabel(AXIS_LABELS[0])
    ax.set_ylabel(AXIS_LABELS[1])
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)


def _png(fig) -> bytes:
    """The figure as PNG bytes (closed)."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def figure_png(panels: Sequence[tuple[str, LinearSafetyProblem, InevitableResult, str]]) -> bytes:
    """Render panels ``(title, problem, result, kind)`` with kind 'recursion' or 'hull' to PNG."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.2), squeeze=False)
    for ax, (title, problem, result, kind) in zip(axes[0], panels, strict=True):
        (plot_recursion if kind == "recursion" else plot_hull)(ax, problem, result)
        ax.set_title(title)
    return _png(fig)


def missed_by_thesis(problem: LinearSafetyProblem, exact, thesis: InevitableResult):
    """Pieces of the exact inevitable set that recursion (6.9) reports safe (not in S, X^k)."""
    blocked = [problem.obstacle, *thesis.sets]
    return [q for p in exact.sets for q in pt.difference(p, blocked)]


def comparison_png(problem: LinearSafetyProblem, exact, thesis: InevitableResult) -> bytes:
    """Exact inevitable set next to recursion (6.9): where they differ (2-D problems)."""
    fig, (ax_exact, ax_thesis) = plt.subplots(1, 2, figsize=(11, 4.2))
    _fill_all(ax_exact, exact.safe, "safe set C (max. controlled invariant)", SAFE)
    _fill_all(ax_exact, exact.sets, "exact inevitable set X \\ C", EXACT)
    _fill(ax_exact, problem.obstacle, **OBSTACLE)
    ax_exact.set_title(f"exact ({exact.iterations} pre-set iterations)")
    _fill(ax_thesis, problem.obstacle, **OBSTACLE)
    _fill_all(ax_thesis, thesis.sets, "thesis $\\cup_k X^k$ (6.9)", RECURSION)
    _fill_all(ax_thesis, missed_by_thesis(problem, exact, thesis),
              "inevitable, but missed by (6.9)", MISSED)
    ax_thesis.set_title("thesis recursion (6.9) vs exact")
    for ax in (ax_exact, ax_thesis):
        _frame(ax, problem)
    return _png(fig)
