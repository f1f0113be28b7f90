"""A sweep's results: the rows so far, DIR/results.csv (streamed, then rewritten whole) and
each run's saved folder DIR/runs/<run_id>/."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from mpfc_drake.metrics import METRICS_BY_ARM
from mpfc_drake.out_dir import write_atomically
from mpfc_drake.sweep.plan import RunSpec

FIXED_COLUMNS = ("run_id", "status", "error")


def stream_metrics(arm: str) -> tuple[str, ...]:
    """results.csv's metric columns while a sweep of ``arm``'s runs runs (the final rewrite
    adds any other)."""
    return ("scenario", "controller", "solver", *METRICS_BY_ARM[arm], "interrupted")


#: A planar sweep's stream_metrics.
STREAM_METRICS = stream_metrics("planar")


def cell(value: Any) -> str:
    """A value as a CSV cell (None: empty; lists and mappings: JSON)."""
    if value is None:
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


class Results:
    """The rows so far, by run index. ``add`` appends a row to DIR/results.csv and flushes it
    (the file grows as runs finish); ``write`` rewrites it atomically in run order with every
    metric column. A row holds run_id, the grid values, seed, status (ok | error), error and
    the run's summary metrics (the NMPC's ok | degraded status as ``run_status``)."""

    def __init__(self, out: FsPath, runs: list[RunSpec], grid_keys: list[str],
                 arm: str = "planar"):
        self.out = FsPath(out)
        self.arm = arm
        """The runs' arm: its summary's columns (stream_metrics)."""
        self.runs = runs
        self.grid_keys = grid_keys
        self.rows: dict[int, dict] = {}
        self.metric: str | None = None
        """The metric of the figure (set by run_sweep)."""
        self.figure: FsPath | None = None
        """summary.png, once drawn."""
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
        if new:  # the header: the fixed columns and the summary's (stream_metrics)
            self._stream_columns = self.columns_head() + list(stream_metrics(self.arm))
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

    def ok_rows(self) -> list[dict]:
        """The rows of the runs that finished (status ok), in run order."""
        return [self.rows[i] for i in sorted(self.rows) if self.rows[i].get("status") == "ok"]

    def run_dir(self, run: RunSpec | str) -> FsPath:
        """DIR/runs/<run_id>: log.npz, summary.json and scenario.yaml of a finished run."""
        return self.out / "runs" / (run if isinstance(run, str) else run.run_id)

    def load_log(self, run: RunSpec | str) -> dict[str, np.ndarray]:
        """A finished run's log (``collect_log``'s arrays, SI units) from its log.npz."""
        with np.load(self.run_dir(run) / "log.npz") as data:
            return {key: data[key] for key in data.files}

    def write(self) -> FsPath:
        """Rewrite DIR/results.csv in run order (a temporary file renamed onto it)."""
        path = self.out / "results.csv"
        cols = self.columns()

        def write_rows(f) -> None:
            w = csv.writer(f)
            w.writerow(cols)
            for i in sorted(self.rows):
                w.writerow([cell(self.rows[i].get(c)) for c in cols])

        return write_atomically(path, write_rows, "w", newline="")
