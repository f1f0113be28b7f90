"""``mpfc-drake sweep``: a scenario over the cross product of parameter grids, in parallel.

Every run is ``load_scenario(SCENARIO, --set overrides + grid overrides)`` then
``simulate``. All runs' scenarios are loaded and checked before anything runs, so a bad key
or value stops the sweep with one line naming the key. The runs then go to a pool of
processes (each run in a fresh Python process of its own, so a native crash or a hang fails
only its row; ``--run-timeout S`` kills a run after S seconds of wall time) or to a Dask
cluster (a local one started here, or ``--scheduler ADDRESS``). SIGINT or SIGTERM stops every
worker within seconds and keeps the finished rows (exit 130 / 143).

Outputs in ``--out DIR``:

* ``runs/<run_id>/``: each run's log.npz, summary.json and scenario.yaml (``save_result``);
* ``results.csv``: one row per run (run_id, the grid keys, seed, status, error, then the
  summary metrics), appended (and flushed) as each run finishes, rewritten atomically in run
  order with every metric column at the end;
* ``summary.png``: a metric against the first grid key, one line per value of the second;
* ``sweep.json``: the sweep's arguments and run list.

A run that raises is recorded as ``status=error`` with its exception; the sweep goes on and
the command exits with 1 if any run failed. An existing non-empty ``--out`` is refused
unless ``--overwrite`` (which removes the old runs first: no stale run folders).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

from mpfc_drake.config import (
    ConfigError,
    load_scenario,
    load_yaml,
    resolve_scenario_path,
    set_duration,
)
from mpfc_drake.metrics import NUMERIC_METRICS

EXECUTORS = ("processes", "dask")
STREAM_METRICS = ("scenario", "controller", "solver", *NUMERIC_METRICS, "interrupted")
"""results.csv's metric columns while the sweep runs (the final rewrite adds any other)."""
FIXED_COLUMNS = ("run_id", "status", "error")
DEFAULT_FORCE_METRIC = "mean_force_last_quarter_N"
DEFAULT_PATH_METRIC = "mean_path_error_after_0.1s_m"
SEED_KEY = "force_sensor.seed"
CONNECT_TIMEOUT = "10s"  # to a --scheduler
KILL_GRACE_S = 2.0
"""Seconds a worker gets between SIGTERM and SIGKILL when the sweep stops it."""
POLL_S = 0.05
"""How often the processes executor looks at its workers [s]."""
ROW_MARK = "MPFC_SWEEP_ROW "
"""Prefix of the line on which a worker process prints its row (JSON)."""
WORKER_COMMAND = (sys.executable, "-m", "mpfc_drake.sweep", "--worker")
"""A worker process: reads run_one's arguments (a JSON list) on stdin, prints its row."""
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


# ----------------------------------------------------------------------------- planning


def parse_grid(text: str) -> tuple[str, list]:
    """Parse ``dotted.key=[v1, v2, ...]`` (the list as YAML) into (key, values)."""
    if "=" not in text:
        raise ConfigError(f"--grid {text}: expected dotted.key=[v1, v2, ...]")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--grid {text}: expected dotted.key=[v1, v2, ...]")
    try:
        values = load_yaml(raw, f"--grid {key}")  # duplicate keys refused, 1e4 a number
    except ConfigError as e:
        detail = str(e).split(": ", 1)[-1]
        raise ConfigError(f"--grid {key}: {raw!r} is not a valid YAML list ({detail})") from None
    if not isinstance(values, list) or not values:
        raise ConfigError(f"--grid {key}: must be a non-empty YAML list like [1, 2], got {raw!r}")
    return key, values


def format_value(value: Any) -> str:
    """A grid value as override text that YAML parses back to the same value."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    return json.dumps(value)  # JSON is YAML: numbers, strings, lists and null round-trip


def cell(value: Any) -> str:
    """A value as a CSV cell (None: empty; lists and mappings: JSON)."""
    if value is None:
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


@dataclass
class RunSpec:
    """One run: its id, its grid values, its seed and the overrides that make it."""

    index: int
    run_id: str
    grid_values: dict[str, Any]
    seed: int
    overrides: list[str]


def plan_runs(scenario: str, grids: list[tuple[str, list]], sets: list[str],
              seeds: int | None, duration: float | None = None) -> tuple[list[RunSpec], Any]:
    """Every run of the sweep, each scenario loaded and checked (ConfigError on the first bad
    one). Returns the runs and the first run's scenario."""
    keys = [k for k, _ in grids]
    dupes = sorted({k for k in keys if keys.count(k) > 1})
    if dupes:
        raise ConfigError(f"--grid {dupes[0]}: given more than once")
    if seeds is not None:
        if SEED_KEY in keys:
            raise ConfigError(f"--grid {SEED_KEY}: conflicts with --seeds")
        if any(s.split("=", 1)[0].strip() == SEED_KEY for s in sets):
            raise ConfigError(f"--set {SEED_KEY}: conflicts with --seeds")
    combos = list(itertools.product(*(values for _, values in grids)))
    seed_list = list(range(seeds)) if seeds is not None else [None]
    n = len(combos) * len(seed_list)
    width = max(3, len(str(n - 1)))
    runs, first = [], None
    for combo, seed in itertools.product(combos, seed_list):
        i = len(runs)
        overrides = list(sets) + [f"{k}={format_value(v)}" for k, v in zip(keys, combo,
                                                                          strict=True)]
        if seed is not None:
            overrides.append(f"{SEED_KEY}={seed}")
        s = load_scenario(scenario, overrides)  # raises ConfigError naming the key
        set_duration(s, duration)
        if first is None:
            first = s
        runs.append(RunSpec(i, f"run{i:0{width}d}", dict(zip(keys, combo, strict=True)),
                            int(s.force_sensor.seed), overrides))
    return runs, first


# ----------------------------------------------------------------------------- the worker


def run_one(scenario: str, overrides: list[str], duration: float | None, run_dir: str,
            run_id: str = "", grid_values: dict | None = None) -> dict:
    """Load, simulate and save one run; return its row (never raises for a failed run).

    Plain data in and out, a top-level function: it pickles for both executors.
    """
    row: dict[str, Any] = {"run_id": run_id, **(grid_values or {})}
    try:
        from mpfc_drake.simulate import save_result, simulate

        s = load_scenario(scenario, overrides)
        row["seed"] = int(s.force_sensor.seed)
        set_duration(s, duration)
        result = simulate(s, duration=duration)
        save_result(result, s, run_dir, overwrite=True)
        summary = dict(result.summary)
        summary["run_status"] = summary.pop("status", "ok")  # ok | degraded (the NMPC's)
        row.update(summary)
        row.update(status="ok", error="")
    except Exception as e:  # noqa: BLE001 - every failure becomes an error row
        row.update(status="error", error=error_text(e))
    return row


def error_text(e: BaseException) -> str:
    msg = " ".join(str(e).split())
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


# ----------------------------------------------------------------------------- results


class Results:
    """The rows so far. ``add`` appends a row to DIR/results.csv and flushes it (the file
    grows as runs finish); ``write`` rewrites it atomically in run order."""

    def __init__(self, out: FsPath, runs: list[RunSpec], grid_keys: list[str]):
        self.out = out
        self.runs = runs
        self.grid_keys = grid_keys
        self.rows: dict[int, dict] = {}
        self._stream_columns: list[str] | None = None

    def add(self, run: RunSpec, row: dict) -> None:
        row = dict(row)
        row.setdefault("run_id", run.run_id)
        row.setdefault("seed", run.seed)
        for k, v in run.grid_values.items():
            row.setdefault(k, v)
        self.rows[run.index] = row
        self._append(row)

    def _append(self, row: dict) -> None:
        path = self.out / "results.csv"
        new = self._stream_columns is None
        if new:  # the header: the fixed columns and the summary's (see NUMERIC_METRICS)
            self._stream_columns = self.columns_head() + list(STREAM_METRICS)
        with open(path, "w" if new else "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(self._stream_columns)
            w.writerow([cell(row.get(c)) for c in self._stream_columns])
            f.flush()
            os.fsync(f.fileno())

    def metric_keys(self) -> list[str]:
        """Summary keys in the order summarize() gives them (first run that has them)."""
        fixed = set(self.columns_head())
        keys: list[str] = []
        for i in sorted(self.rows):
            for k in self.rows[i]:
                if k not in fixed and k not in keys:
                    keys.append(k)
        return keys

    def columns_head(self) -> list[str]:
        return ["run_id", *self.grid_keys, "seed", "status", "error"]

    def columns(self) -> list[str]:
        return self.columns_head() + self.metric_keys()

    def n_errors(self) -> int:
        return sum(r.get("status") != "ok" for r in self.rows.values())

    def write(self) -> FsPath:
        path = self.out / "results.csv"
        cols = self.columns()
        fd, tmp = tempfile.mkstemp(prefix=".results-", suffix=".csv", dir=self.out)
        try:
            with os.fdopen(fd, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(cols)
                for i in sorted(self.rows):
                    w.writerow([cell(self.rows[i].get(c)) for c in cols])
            os.replace(tmp, path)
        except BaseException:
            FsPath(tmp).unlink(missing_ok=True)
            raise
        return path


# ----------------------------------------------------------------------------- executors


def _as_float(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _worker_env() -> dict[str, str]:
    """The environment of a worker: this process's, with this package first on the path (the
    worker runs the same code as the sweep, whatever is installed)."""
    import mpfc_drake

    env = os.environ.copy()
    root = str(FsPath(mpfc_drake.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM the worker's process group, SIGKILL it after KILL_GRACE_S."""
    for sig, wait in ((signal.SIGTERM, KILL_GRACE_S), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _tail(f, n: int = 300) -> str:
    f.seek(0)
    lines = [ln for ln in f.read().decode(errors="replace").splitlines() if ln.strip()]
    return " ".join(lines[-1].split())[:n] if lines else ""


def _worker_row(returncode: int, out_f, err_f) -> dict:
    """The row a finished worker printed, or an error row saying how it died."""
    out_f.seek(0)
    for line in reversed(out_f.read().decode(errors="replace").splitlines()):
        if line.startswith(ROW_MARK):
            return json.loads(line[len(ROW_MARK):])
    if returncode < 0:
        try:
            how = f"crashed ({signal.Signals(-returncode).name})"
        except ValueError:
            how = f"crashed (signal {-returncode})"
    else:
        how = f"exited with code {returncode}"
    tail = _tail(err_f)
    return {"status": "error", "error": f"WorkerError: the run's process {how}"
            + (f": {tail}" if tail else "")}


def _iter_processes(jobs: list[tuple[RunSpec, tuple]], workers: int,
                    run_timeout: float | None = None):
    """Each run in a Python process of its own (``python -m mpfc_drake.sweep --worker``), at
    most ``workers`` at a time; yields (run, row) as each finishes. Closing the generator (or
    an exception in it) stops every worker still running."""
    pending = list(jobs)
    running: dict[subprocess.Popen, tuple] = {}
    env = _worker_env()
    try:
        while pending or running:
            while pending and len(running) < workers:
                run, args = pending.pop(0)
                out_f, err_f = tempfile.TemporaryFile(), tempfile.TemporaryFile()
                proc = subprocess.Popen(list(WORKER_COMMAND),
                                        stdin=subprocess.PIPE, stdout=out_f, stderr=err_f,
                                        env=env, start_new_session=True)
                running[proc] = (run, time.monotonic(), out_f, err_f)
                proc.stdin.write(json.dumps(list(args)).encode())
                proc.stdin.close()
            time.sleep(POLL_S)
            for proc in list(running):
                run, started, out_f, err_f = running[proc]
                if proc.poll() is None:
                    if run_timeout is None or time.monotonic() - started <= run_timeout:
                        continue
                    _stop(proc)
                    row = {"status": "error",
                           "error": f"TimeoutError: stopped after --run-timeout {run_timeout:g} s"}
                else:
                    row = _worker_row(proc.returncode, out_f, err_f)
                del running[proc]
                out_f.close()
                err_f.close()
                yield run, row
    finally:
        procs = list(running)
        for proc in procs:  # SIGTERM all first, then wait: stopping takes one grace period
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except (ProcessLookupError, PermissionError):
                pass
        for proc in procs:
            _stop(proc)
            for f in running[proc][2:]:
                f.close()


def _worker_main() -> int:
    """``python -m mpfc_drake.sweep --worker``: run_one on the JSON argument list read from
    stdin; print the row on one ROW_MARK line."""
    args = json.loads(sys.stdin.read())
    row = run_one(*args)
    sys.stdout.write(ROW_MARK + json.dumps(row) + "\n")
    sys.stdout.flush()
    return 0


def _connect_dask(workers: int, n_runs: int, scheduler: str | None):
    """A Dask client (and the LocalCluster it owns, or None), connected before any output."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("--executor dask: needs dask.distributed "
                          "(pip install 'dask[distributed]')") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as e:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect "
                              f"({error_text(e)})") from None
    cluster = LocalCluster(n_workers=min(workers, n_runs), processes=True,
                           threads_per_worker=1, dashboard_address=None)
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def _close_dask(client, cluster) -> None:
    try:
        client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _iter_dask(jobs: list[tuple[RunSpec, tuple]], client, cluster):
    from distributed import as_completed

    try:
        futures, tag = {}, uuid.uuid4().hex[:8]
        for run, args in jobs:
            fut = client.submit(run_one, *args, key=f"mpfc-sweep-{run.run_id}-{tag}",
                                pure=False)
            futures[fut] = run
        for fut in as_completed(list(futures)):
            run = futures[fut]
            try:
                yield run, fut.result()
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker
                yield run, {"status": "error", "error": error_text(e)}
    finally:
        _close_dask(client, cluster)


# ----------------------------------------------------------------------------- figure


def plot_summary(results: Results, metric: str, path: FsPath, title: str) -> FsPath:
    """``metric`` against the first grid key; one line per value of the second grid key.
    Other grid keys and seeds are averaged (the error bars: their standard deviation)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    keys = results.grid_keys
    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xkey = keys[0]
    xvals = _unique([r.grid_values[xkey] for r in results.runs])
    xs_num = [_as_float(v) for v in xvals]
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
                y = _as_float(row.get(metric)) if row.get("status") == "ok" else None
                if y is not None and math.isfinite(y):
                    vals.append(y)
            n = len(vals)
            mean = sum(vals) / n if n else math.nan
            means.append(mean)
            stds.append(math.sqrt(sum((v - mean) ** 2 for v in vals) / n) if n else math.nan)
        label = None if g is None else f"{keys[1]} = {cell(g)}"
        if averaged:
            ax.errorbar(xpos, means, yerr=stds, marker="o", capsize=3, label=label)
        else:
            ax.plot(xpos, means, marker="o", label=label)
    if not numeric:
        ax.set_xticks(xpos, [cell(v) for v in xvals])
    ax.set_xlabel(xkey)
    ax.set_ylabel(metric + (" (mean ± std)" if averaged else ""))
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if len(groups) > 1 or groups[0] is not None:
        ax.legend(fontsize="small")
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=".summary-", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    except BaseException:
        FsPath(tmp).unlink(missing_ok=True)
        raise
    return path


def _unique(values: list) -> list:
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


# ----------------------------------------------------------------------------- command


def _validate_args(args) -> None:
    if args.executor not in EXECUTORS:
        raise ConfigError(f"--executor: must be one of {' | '.join(EXECUTORS)}, "
                          f"got {args.executor!r}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    if args.scheduler is not None and args.executor != "dask":
        raise ConfigError("--scheduler: only with --executor dask")
    if args.scheduler is not None and not args.scheduler.strip():
        raise ConfigError("--scheduler: must be an address like tcp://HOST:8786")
    if args.seeds is not None and args.seeds < 1:
        raise ConfigError(f"--seeds: must be >= 1, got {args.seeds}")
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError(f"--duration: must be > 0, got {args.duration}")
    if not args.grid:
        raise ConfigError("--grid: give at least one dotted.key=[v1, v2, ...]")
    if args.run_timeout is not None:
        if not (math.isfinite(args.run_timeout) and args.run_timeout > 0):
            raise ConfigError(f"--run-timeout: must be a number of seconds > 0, "
                              f"got {args.run_timeout}")
        if args.executor != "processes":
            raise ConfigError("--run-timeout: only with --executor processes")
    if args.metric is not None and args.metric not in NUMERIC_METRICS:
        raise ConfigError(f"--metric {args.metric}: not a summary metric; allowed: "
                          + ", ".join(NUMERIC_METRICS))


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like SIGINT so the sweep stops its workers and keeps its rows."""


def _raise_terminated(signum, frame):
    raise _Terminated


def _cmd_sweep(args) -> int:
    from tqdm import tqdm

    from mpfc_drake.simulate import check_out_dir

    _validate_args(args)
    check_out_dir(args.out, args.overwrite, marker="sweep.json")  # a file, non-empty: stop now
    grids = [parse_grid(text) for text in args.grid]
    scenario_file = str(resolve_scenario_path(args.scenario).resolve())  # workers' cwd may differ
    runs, first = plan_runs(scenario_file, grids, args.set or [], args.seeds, args.duration)
    if args.seeds is not None and first.force_sensor.noise_std == 0.0:
        print("note: force_sensor.noise_std is 0, so the seeds change nothing", file=sys.stderr)
    metric = args.metric or (DEFAULT_FORCE_METRIC if first.environment.kind != "none"
                             else DEFAULT_PATH_METRIC)
    workers = args.workers or os.cpu_count() or 1

    dask = _connect_dask(workers, len(runs), args.scheduler) if args.executor == "dask" else None
    try:
        out = FsPath(args.out).resolve()
        if args.overwrite and out.is_dir():
            shutil.rmtree(out)  # replaced whole: no stale run folders or rows
        (out / "runs").mkdir(parents=True, exist_ok=True)
        grid_keys = [k for k, _ in grids]
        (out / "sweep.json").write_text(json.dumps({
            "scenario": args.scenario, "scenario_file": scenario_file,
            "grid": {k: v for k, v in grids}, "set": args.set or [], "seeds": args.seeds,
            "duration": args.duration, "executor": args.executor, "workers": workers,
            "scheduler": args.scheduler, "metric": metric,
            "runs": [{"run_id": r.run_id, "overrides": r.overrides} for r in runs],
        }, indent=2) + "\n")
    except BaseException:
        if dask is not None:
            _close_dask(*dask)
        raise
    results = Results(out, runs, grid_keys)
    jobs = [(r, (scenario_file, r.overrides, args.duration, str(out / "runs" / r.run_id),
                 r.run_id, r.grid_values)) for r in runs]
    stream = (_iter_processes(jobs, workers, args.run_timeout) if dask is None
              else _iter_dask(jobs, *dask))

    bar = tqdm(total=len(runs), unit="run", desc="sweep", file=sys.stderr)
    stopped_by = None
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        for run, row in stream:
            results.add(run, row)
            bar.update(1)
            bar.set_postfix(errors=results.n_errors(), refresh=False)
    except KeyboardInterrupt as e:
        stopped_by = signal.SIGTERM if isinstance(e, _Terminated) else signal.SIGINT
    finally:
        bar.close()
        stream.close()  # on an interrupt: stop every worker, close the pool / cluster
        signal.signal(signal.SIGTERM, previous)
        for tmp in (out / "runs").glob(".*.tmp-*"):  # a stopped run's unfinished folder
            shutil.rmtree(tmp, ignore_errors=True)
    csv_path = results.write()
    if stopped_by is not None:
        print(f"interrupted ({stopped_by.name}): stopped the workers; {csv_path} keeps the "
              f"{len(results.rows)} finished of {len(runs)} runs", file=sys.stderr)
        return EXIT_SIGNAL[stopped_by]

    ok_rows = [r for r in results.rows.values() if r.get("status") == "ok"]
    metric_keys = results.metric_keys()
    if ok_rows and metric not in metric_keys:
        raise ConfigError(f"--metric {metric}: not a summary metric; allowed: "
                          + ", ".join(metric_keys))
    if ok_rows and all(_as_float(r.get(metric)) is None for r in ok_rows):
        print(f"note: {metric} has no numeric value in any run (summary.png is empty)",
              file=sys.stderr)
    fig = plot_summary(results, metric, out / "summary.png",
                       f"{first.name}: {len(ok_rows)}/{len(runs)} runs ok")
    errors = results.n_errors()
    for i in sorted(results.rows):
        row = results.rows[i]
        if row.get("status") != "ok":
            print(f"{row.get('run_id')}: {row.get('error')}", file=sys.stderr)
    print(f"wrote {csv_path} ({len(runs)} runs, {errors} failed) and {fig}", file=sys.stderr)
    return 1 if errors else 0


def add_sweep_parser(sub) -> None:
    """Register ``sweep`` on the ``mpfc-drake`` subparsers."""
    p = sub.add_parser("sweep", help="simulate a scenario over a grid of overrides in parallel",
                       description="Simulate a scenario over the cross product of "
                       "parameter grids, in parallel.")
    p.add_argument("scenario", help="a name from `mpfc-drake list` or a path to a .yaml file")
    p.add_argument("--grid", action="append", metavar="KEY=[V1,V2,...]",
                   help="a scenario key and its values, a YAML list (repeatable: cross product)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key in every run, value parsed as YAML (repeatable)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="repeat each grid point with force_sensor.seed = 0 .. N-1")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="parallel runs (default: the number of CPUs; not used with --scheduler)")
    p.add_argument("--executor", default="processes", metavar="|".join(EXECUTORS),
                   help="processes (default) or dask")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a running Dask scheduler (with --executor dask); default: a local "
                        "cluster of --workers processes")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time per run [s] (default: simulation.duration)")
    p.add_argument("--metric", default=None,
                   help=f"metric of summary.png (default {DEFAULT_FORCE_METRIC} with an "
                        f"environment, else {DEFAULT_PATH_METRIC})")
    p.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="stop a run after S seconds of wall time (an error row); "
                        "--executor processes only")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing non-empty --out folder whole")
    p.set_defaults(func=_cmd_sweep)


if __name__ == "__main__" and sys.argv[1:] == ["--worker"]:
    sys.exit(_worker_main())
