"""The figure of a sweep: a summary metric against the first grid key (``summary.png``)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mpfc_drake.out_dir import write_atomically
from mpfc_drake.plots.run import DPI

if TYPE_CHECKING:
    from mpfc_drake.sweep.results import Results


def as_float(value: Any) -> float | None:
    """``value`` as a float, or None for booleans, None and text that is not a number."""
    if isinstance(value, bool) or value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _label(value: Any) -> str:
    """A grid value as text (as in results.csv)."""
    if value is None:
        return ""
    return json.dumps(value) if isinstance(value, list | dict) else str(value)


def _unique(values: list) -> list:
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


def sweep_figure(results: Results, metric: str, title: str) -> Figure:
    """``metric`` of the ok rows against the first grid key; one line per value of the
    second grid key. Other grid keys and seeds are averaged (the error bars: their standard
    deviation)."""
    keys = results.grid_keys
    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xkey = keys[0]
    xvals = _unique([r.grid_values[xkey] for r in results.runs])
    xs_num = [as_float(v) for v in xvals]
    numeric = all(x is not None for x in xs_num)
    xpos = xs_num if numeric else list(range(len(xvals)))
    groups = _unique([r.grid_values[keys[1]] for r in results.runs]) if len(keys) > 1 else [None]
    averaged = len(keys) > 2 or len({r.seed for r in results.runs}) > 1
    for g in groups:
        means, stds = [], []
        for xv in xvals:
            vals = []
            for r in results.runs:
                if r.grid_values[xkey] != xv or (g is not None and r.grid_values[keys[1]] != g):
                    continue
                row = results.rows.get(r.index, {})
                y = as_float(row.get(metric)) if row.get("status") == "ok" else None
                if y is not None and math.isfinite(y):
                    vals.append(y)
            n = len(vals)
            mean = sum(vals) / n if n else math.nan
            means.append(mean)
            stds.append(math.sqrt(sum((v - mean) ** 2 for v in vals) / n) if n else math.nan)
        label = None if g is None else f"{keys[1]} = {_label(g)}"
        if averaged:
            ax.errorbar(xpos, means, yerr=stds, marker="o", capsize=3, label=label)
        else:
            ax.plot(xpos, means, marker="o", label=label)
    if not numeric:
        ax.set_xticks(xpos, [_label(v) for v in xvals])
    ax.set_xlabel(xkey)
    ax.set_ylabel(metric + (" (mean ± std)" if averaged else ""))
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if len(groups) > 1 or groups[0] is not None:
        ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def plot_sweep_summary(results: Results, metric: str, path: str | os.PathLike,
                       title: str) -> FsPath:
    """:func:`sweep_figure` written atomically (a temporary PNG renamed onto ``path``)."""
    fig = sweep_figure(results, metric, title)
    return write_atomically(path, lambda f: fig.savefig(f, dpi=DPI, format="png"))
