"""A scenario over a grid of overrides, in parallel: planning (``plan``: grids -> RunSpecs),
running (``run``: one executor path on Dask, each run a process of its own), results
(``results``: results.csv and the run folders), the library function ``run_sweep`` (``api``)
and the ``mpfc-drake sweep`` command (``cli``). The figure is ``mpfc_drake.plots.sweep``.

    from mpfc_drake.sweep import run_sweep
    results = run_sweep("impedance_circle", [("environment.stiffness", [4000, 6000])],
                        duration=0.1, out="out/sweep")
"""

from mpfc_drake.sweep.api import EXIT_SIGNAL, SweepInterrupted, run_sweep
from mpfc_drake.sweep.cli import EXECUTORS, add_sweep_parser
from mpfc_drake.sweep.plan import (
    DEFAULT_FORCE_METRIC,
    DEFAULT_PATH_METRIC,
    SEED_KEY,
    RunSpec,
    format_value,
    grid_points,
    parse_grid,
    plan_runs,
)
from mpfc_drake.sweep.results import FIXED_COLUMNS, STREAM_METRICS, Results, cell
from mpfc_drake.sweep.run import (
    CONNECT_TIMEOUT,
    KILL_GRACE_S,
    POLL_S,
    ROW_MARK,
    WORKER_COMMAND,
    error_text,
    run_one,
)


def plot_summary(results: Results, metric: str, path, title: str):
    """summary.png of ``results`` (kept name; see mpfc_drake.plots.plot_sweep_summary)."""
    from mpfc_drake.plots.sweep import plot_sweep_summary

    return plot_sweep_summary(results, metric, path, title)


__all__ = ["CONNECT_TIMEOUT", "DEFAULT_FORCE_METRIC", "DEFAULT_PATH_METRIC", "EXECUTORS",
           "EXIT_SIGNAL", "FIXED_COLUMNS", "KILL_GRACE_S", "POLL_S", "ROW_MARK", "SEED_KEY",
           "STREAM_METRICS", "WORKER_COMMAND", "Results", "RunSpec", "SweepInterrupted",
           "add_sweep_parser", "cell", "error_text", "format_value", "grid_points",
           "parse_grid", "plan_runs", "plot_summary", "run_one", "run_sweep"]
