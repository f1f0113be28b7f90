"""PNG figures: one run's (``plots.run``: Fig. 5.2 / 5.4, overlays of Fig. 5.6) and a sweep's
(``plots.sweep``: a metric against the grid)."""

from mpfc_drake.plots.run import (
    BOUND_STYLE,
    DPI,
    DirectionOf,
    environment_surface,
    plot_force_comparison,
    plot_run,
    plot_run_grid,
)
from mpfc_drake.plots.sweep import plot_sweep_summary, sweep_figure

__all__ = ["BOUND_STYLE", "DPI", "DirectionOf", "environment_surface", "plot_force_comparison",
           "plot_run", "plot_run_grid", "plot_sweep_summary", "sweep_figure"]
