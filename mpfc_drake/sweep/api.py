"""``run_sweep``: a scenario over a grid of overrides, in parallel, from a script or the CLI."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

from mpfc_drake.config import ConfigError, resolve_scenario_path
from mpfc_drake.sweep import run as executor
from mpfc_drake.sweep.forkserver import ForkServer
from mpfc_drake.sweep.plan import (
    Grid,
    RunSpec,
    check_metric,
    check_options,
    default_metric,
    plan_runs,
    run_overrides,
)
from mpfc_drake.sweep.results import Results

EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


class SweepInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the sweep: every worker stopped, ``results`` (on disk in
    results.csv) holds the finished rows; ``signal`` is the one that arrived."""

    def __init__(self, results: Results, signum: signal.Signals):
        super().__init__(f"interrupted ({signum.name})")
        self.results = results
        self.signal = signum


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like SIGINT so the sweep stops its workers and keeps its rows."""


def _raise_terminated(signum, frame):
    raise _Terminated


def _ignore(signum, frame):
    pass


def run_sweep(scenario: str, grids: Sequence[Grid] = (), sets: Sequence[str] = (), *,
              out: str | os.PathLike, points: Sequence[Mapping[str, Any]] | None = None,
              seeds: int | None = None, duration: float | None = None,
              workers: int | None = None, scheduler: str | None = None,
              run_timeout: float | None = None, metric: str | None = None,
              overwrite: bool = False, figure: bool = True, progress: bool = True,
              priority: Callable[[RunSpec], float] | None = None,
              on_row: Callable[[Results, RunSpec], None] | None = None,
              fork_server: ForkServer | None = None) -> Results:
    """Simulate ``scenario`` (a name or a .yaml path) at every point of the sweep, in parallel.

    The points are the cross product of ``grids`` ((key, values) pairs, e.g.
    ``[("environment.stiffness", [5e3, 1e4])]``) or the explicit ``points`` (a list of
    {key: value}, for coupled values); ``sets`` ("key=value" overrides) apply to every run,
    ``seeds`` repeats each point with force_sensor.seed = 0 .. seeds-1 and ``duration`` [s]
    replaces simulation.duration. Every run's scenario and every option is checked before
    anything runs (ConfigError naming the key).

    The runs go to Dask: a LocalCluster of ``workers`` threads (default: the number of CPUs)
    or the cluster at ``scheduler``; each run is a Python process of its own (a crash fails
    only its row; ``run_timeout`` [s] stops a run that takes longer), on the local cluster
    forked from a fork server that has imported the simulation once. ``out`` receives
    runs/<run_id>/ (log.npz, summary.json, scenario.yaml), results.csv (a row appended as
    each run finishes, rewritten in run order at the end), sweep.json (the arguments and run
    list) and, with ``figure``, summary.png (``metric`` against the first grid key). An
    existing non-empty ``out`` is refused unless ``overwrite`` (replaced whole).

    ``priority(run)``: runs of a higher priority start first (default: in run order; the
    run folders, ids and results.csv's final order stay the run order).
    ``on_row(results, run)`` is called in this thread as each run finishes, once its row
    (``results.rows[run.index]``) is in results.csv, e.g. to start on a finished run's
    figures while the others run; what it raises stops the sweep.
    ``fork_server``: one started earlier (``forkserver.start``, e.g. before the caller's own
    imports: it preloads while they run), used instead of a new one and closed at the end.

    Returns the Results (a failed run is a row with status error). SIGINT, or SIGTERM when
    called from the main thread, stops every worker and raises SweepInterrupted carrying the
    finished rows.
    """
    from mpfc_drake.runner import check_out_dir

    try:
        check_options(workers, seeds, duration, run_timeout, metric)
        if scheduler is not None and not scheduler.strip():
            raise ConfigError("--scheduler: must be an address like tcp://HOST:8786")
        # a file, non-empty: stop now (a link is written through: out is resolved below)
        check_out_dir(out, overwrite, marker="sweep.json", allow_link=True)
        grids = [(k, list(v)) for k, v in grids]
        scenario_file = str(resolve_scenario_path(scenario).resolve())  # workers' cwd may differ
        first_overrides = run_overrides(grids, list(sets), seeds, points)[0][1]
    except BaseException:
        if fork_server is not None:
            fork_server.close()
        raise
    # The fork server preloads (on another core, ~1 s) while the runs' scenarios are loaded
    # and checked and Dask starts; a --scheduler's tasks run elsewhere and start their runs'
    # processes afresh.
    if scheduler is not None and fork_server is not None:
        fork_server.close()
    server = executor.start_fork_server((scenario_file, first_overrides), fork_server) \
        if scheduler is None else None
    try:
        runs, first = plan_runs(scenario_file, grids, list(sets), seeds, duration, points)
        if seeds is not None and first.force_sensor.noise_std == 0.0:
            print("note: force_sensor.noise_std is 0, so the seeds change nothing",
                  file=sys.stderr)
        check_metric(metric, first.arm)
        metric = metric or default_metric(first)
        priorities = [0.0 if priority is None else float(priority(r)) for r in runs]
        workers = workers or os.cpu_count() or 1
        grid_keys = list(runs[0].grid_values)
        dask = executor.connect(workers, len(runs), scheduler)
    except BaseException:
        executor.stop_fork_server(server)
        raise
    try:
        out = FsPath(out).resolve()
        if overwrite and out.is_dir():
            shutil.rmtree(out)  # replaced whole: no stale run folders or rows
        (out / "runs").mkdir(parents=True, exist_ok=True)
        (out / "sweep.json").write_text(json.dumps({
            "scenario": str(scenario), "scenario_file": scenario_file,
            "grid": {k: v for k, v in grids} if points is None else None,
            "points": None if points is None else [dict(p) for p in points],
            "set": list(sets), "seeds": seeds, "duration": duration, "executor": "dask",
            "workers": workers, "scheduler": scheduler, "run_timeout": run_timeout,
            "metric": metric,
            "runs": [{"run_id": r.run_id, "overrides": r.overrides} for r in runs],
        }, indent=2) + "\n")
        results = Results(out, runs, grid_keys, first.arm)
        _execute(results, scenario_file, duration, dask[0], run_timeout, progress, server,
                 priorities, on_row)
    finally:
        try:
            executor.close(*dask)
        finally:
            executor.stop_fork_server(server)

    results.metric = metric
    ok_rows = results.ok_rows()
    if ok_rows and metric not in results.metric_keys():
        raise ConfigError(f"--metric {metric}: not a summary metric; allowed: "
                          + ", ".join(results.metric_keys()))
    if figure:
        from mpfc_drake.plots.sweep import as_float, plot_sweep_summary

        if ok_rows and all(as_float(r.get(metric)) is None for r in ok_rows):
            print(f"note: {metric} has no numeric value in any run (summary.png is empty)",
                  file=sys.stderr)
        results.figure = plot_sweep_summary(results, metric, out / "summary.png",
                                            f"{first.name}: {len(ok_rows)}/{len(runs)} runs ok")
    return results


def _execute(results: Results, scenario_file: str, duration: float | None, client,
             run_timeout: float | None, progress: bool, server: str | None,
             priorities: Sequence[float] | None,
             on_row: Callable[[Results, RunSpec], None] | None) -> None:
    """Every run through the executor, each row added as it finishes; results.csv rewritten
    whole at the end, also after SIGINT / SIGTERM (then SweepInterrupted)."""
    from tqdm import tqdm

    out = results.out
    jobs = [(r, [scenario_file, r.overrides, duration, str(results.run_dir(r)), r.run_id,
                 r.grid_values]) for r in results.runs]
    stream = executor.iter_rows(jobs, client, run_timeout, server, priorities)
    bar = tqdm(total=len(jobs), unit="run", desc="sweep", file=sys.stderr, disable=not progress)
    stopped_by = None
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        for run, row in stream:
            results.add(run, row)
            bar.update(1)
            bar.set_postfix(errors=results.n_errors(), refresh=False)
            if on_row is not None:
                on_row(results, run)
    except KeyboardInterrupt as e:
        stopped_by = signal.SIGTERM if isinstance(e, _Terminated) else signal.SIGINT
    finally:
        if previous is not None:  # a repeated SIGTERM must not cut the stopping short
            signal.signal(signal.SIGTERM, _ignore)  # not SIG_IGN: a child would inherit it
        bar.close()
        stream.close()  # on an interrupt: stop every worker (bounded by STOP_WAIT_S)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        for tmp in (out / "runs").glob(".*.tmp-*"):  # a stopped run's unfinished folder
            shutil.rmtree(tmp, ignore_errors=True)
    results.write()
    if stopped_by is not None:
        raise SweepInterrupted(results, stopped_by)
