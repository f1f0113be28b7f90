"""A scenario over a grid of overrides, in parallel: planning (``plan``: grids -> RunSpecs),
running (``run``: one executor path on Dask, each run a process of its own), results
(``results``: results.csv and the run folders), the library function ``run_sweep`` (``api``)
and the ``mpfc-drake sweep`` command (``cli``). The figure is ``mpfc_drake.plots.sweep``.

    from mpfc_drake.sweep import run_sweep
    results = run_sweep("impedance_circle", [("environment.stiffness", [4000, 6000])],
                        duration=0.1, out="out/sweep")
"""

from __future__ import annotations

from mpfc_drake import lazy_getattr

_MODULE_OF = {
    "EXIT_SIGNAL": "api", "SweepInterrupted": "api", "run_sweep": "api",
    "EXECUTORS": "cli", "add_sweep_parser": "cli",
    "DEFAULT_FORCE_METRIC": "plan", "DEFAULT_PATH_METRIC": "plan", "SEED_KEY": "plan",
    "RunSpec": "plan", "format_value": "plan", "grid_points": "plan", "parse_grid": "plan",
    "plan_runs": "plan",
    "FIXED_COLUMNS": "results", "STREAM_METRICS": "results", "Results": "results",
    "cell": "results",
    "CONNECT_TIMEOUT": "run", "KILL_GRACE_S": "run", "POLL_S": "run", "ROW_MARK": "run",
    "WORKER_COMMAND": "run", "error_text": "run", "run_one": "run",
}
"""The package's names, each resolved on first access from its module: importing
``mpfc_drake.sweep.forkserver`` alone (to start a sweep's fork server before a program's
own imports) imports neither pydrake nor Dask."""


__getattr__ = lazy_getattr(__name__, _MODULE_OF,
                           ("api", "cli", "forkserver", "plan", "results", "run"))


def plot_summary(results, metric: str, path, title: str):
    """summary.png of ``results`` (kept name; see mpfc_drake.plots.plot_sweep_summary)."""
    from mpfc_drake.plots.sweep import plot_sweep_summary

    return plot_sweep_summary(results, metric, path, title)


__all__ = ["CONNECT_TIMEOUT", "DEFAULT_FORCE_METRIC", "DEFAULT_PATH_METRIC", "EXECUTORS",
           "EXIT_SIGNAL", "FIXED_COLUMNS", "KILL_GRACE_S", "POLL_S", "ROW_MARK", "SEED_KEY",
           "STREAM_METRICS", "WORKER_COMMAND", "Results", "RunSpec", "SweepInterrupted",
           "add_sweep_parser", "cell", "error_text", "format_value", "grid_points",
           "parse_grid", "plan_runs", "plot_summary", "run_one", "run_sweep"]
