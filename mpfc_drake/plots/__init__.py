"""PNG figures: one run's (``plots.run``: Fig. 5.2 / 5.4, overlays of Fig. 5.6) and a sweep's
(``plots.sweep``: a metric against the grid); ``plots.processes`` draws figures in worker
processes, ``plots.names`` names a run's figures. matplotlib is imported with the first
figure function used (these names are resolved on first access), so a program can import
``plots.processes`` or ``plots.names`` without it."""

from __future__ import annotations

from mpfc_drake import lazy_getattr

_MODULE_OF = {
    "BOUND_STYLE": "run", "DPI": "run", "DirectionOf": "run", "environment_surface": "run",
    "plot_force_comparison": "run", "plot_run": "run", "plot_run_grid": "run",
    "plot_sweep_summary": "sweep", "sweep_figure": "sweep",
}

__all__ = sorted(_MODULE_OF)


__getattr__ = lazy_getattr(__name__, _MODULE_OF, ("names", "processes", "run", "sweep"))
