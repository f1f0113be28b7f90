"""``mpfc-drake sweep``: the command line of :func:`mpfc_drake.sweep.run_sweep`."""

from __future__ import annotations

import sys

from mpfc_drake.config import ConfigError
from mpfc_drake.sweep.api import EXIT_SIGNAL, SweepInterrupted, run_sweep
from mpfc_drake.sweep.plan import (
    DEFAULT_FORCE_METRIC,
    DEFAULT_METRICS,
    DEFAULT_PATH_METRIC,
    parse_grid,
)

EXECUTORS = ("processes", "dask")
"""Accepted by ``--executor`` for existing commands: both are the one Dask path (each run in
a process of its own, on a LocalCluster or the ``--scheduler``)."""


def _check_executor(args) -> None:
    if args.executor is not None and args.executor not in EXECUTORS:
        raise ConfigError(f"--executor: must be one of {' | '.join(EXECUTORS)}, "
                          f"got {args.executor!r}")
    if args.scheduler is not None and args.executor == "processes":
        raise ConfigError("--scheduler: a running Dask cluster; not with --executor processes "
                          "(the local cluster)")
    if not args.grid:
        raise ConfigError("--grid: give at least one dotted.key=[v1, v2, ...]")


def _cmd_sweep(args) -> int:
    _check_executor(args)
    grids = [parse_grid(text) for text in args.grid]
    try:
        results = run_sweep(args.scenario, grids, args.set or [], out=args.out,
                            seeds=args.seeds, duration=args.duration, workers=args.workers,
                            scheduler=args.scheduler, run_timeout=args.run_timeout,
                            metric=args.metric, overwrite=args.overwrite)
    except SweepInterrupted as e:
        print(f"interrupted ({e.signal.name}): stopped the workers; "
              f"{e.results.out / 'results.csv'} keeps the {len(e.results.rows)} finished of "
              f"{len(e.results.runs)} runs", file=sys.stderr)
        return EXIT_SIGNAL[e.signal]
    errors = results.n_errors()
    for i in sorted(results.rows):
        row = results.rows[i]
        if row.get("status") != "ok":
            print(f"{row.get('run_id')}: {row.get('error')}", file=sys.stderr)
    print(f"wrote {results.out / 'results.csv'} ({len(results.runs)} runs, {errors} failed) "
          f"and {results.figure}", file=sys.stderr)
    return 1 if errors else 0


def add_sweep_parser(sub) -> None:
    """Register ``sweep`` on the ``mpfc-drake`` subparsers."""
    p = sub.add_parser("sweep", help="simulate a scenario over a grid of overrides",
                       description="Simulate a scenario over the cross product of "
                       "parameter grids, in parallel (Dask; each run a process of its own).")
    p.add_argument("scenario", help="a name from `mpfc-drake list` or a path to a .yaml file")
    p.add_argument("--grid", action="append", metavar="KEY=[V1,V2,...]",
                   help="a scenario key and its values, a YAML list (repeatable: cross product)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key in every run, value parsed as YAML (repeatable)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="repeat each grid point with force_sensor.seed = 0 .. N-1")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="parallel runs (default: the number of CPUs; not used with --scheduler)")
    p.add_argument("--executor", default=None, metavar="|".join(EXECUTORS),
                   help="kept for existing commands: both run on Dask, each run in a "
                        "process of its own")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a running Dask scheduler; default: a local cluster of --workers "
                        "threads, each supervising one run's process")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time per run [s] (default: simulation.duration)")
    p.add_argument("--metric", default=None,
                   help=f"metric of summary.png (default: the planar arm's {DEFAULT_FORCE_METRIC}"
                        f" with an environment, else {DEFAULT_PATH_METRIC}; the seven-joint "
                        f"arm's {' / '.join(DEFAULT_METRICS['lwr7'])})")
    p.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="stop a run after S seconds of wall time (an error row)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing non-empty --out folder whole")
    p.set_defaults(func=_cmd_sweep)
