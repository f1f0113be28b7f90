"""Planning a sweep: grids -> grid points -> RunSpecs, every run's scenario checked first.

A sweep's runs are ``load_scenario(SCENARIO, sets + the point's overrides)`` (either arm);
all are loaded and checked before anything runs, so a bad key or value stops the sweep with
one line naming the key (ConfigError).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mpfc_drake.config import ConfigError, load_scenario, load_yaml, set_duration
from mpfc_drake.config.loader import check_text_size
from mpfc_drake.metrics import METRICS_BY_ARM

SEED_KEY = "force_sensor.seed"
DEFAULT_FORCE_METRIC = "mean_force_last_quarter_N"
DEFAULT_PATH_METRIC = "mean_path_error_after_0.1s_m"
#: The figure's default metrics by arm: (with an environment, without).
DEFAULT_METRICS = {"planar": (DEFAULT_FORCE_METRIC, DEFAULT_PATH_METRIC),
                   "lwr7": ("mean_normal_force_last_second_N", "mean_path_error_after_0.2s_m")}

Grid = tuple[str, Sequence[Any]]
"""A scenario key and its values: ``("environment.stiffness", [4000, 6000])``."""


def parse_grid(text: str) -> tuple[str, list]:
    """Parse ``dotted.key=[v1, v2, ...]`` (the list as YAML) into (key, values)."""
    if "=" not in text:
        raise ConfigError(f"--grid {text}: expected dotted.key=[v1, v2, ...]")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--grid {text}: expected dotted.key=[v1, v2, ...]")
    check_text_size(len(raw.encode("utf-8", "surrogatepass")), f"--grid {key}")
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


@dataclass
class RunSpec:
    """One run: its id, its grid values, its seed and the overrides that make it."""

    index: int
    run_id: str
    grid_values: dict[str, Any]
    seed: int
    overrides: list[str]


def grid_points(grids: Sequence[Grid]) -> list[dict[str, Any]]:
    """The cross product of ``grids`` as points {key: value}, the first key varying slowest."""
    if not grids:
        raise ConfigError("--grid: give at least one dotted.key=[v1, v2, ...]")
    keys = [k for k, _ in grids]
    dupes = sorted({k for k in keys if keys.count(k) > 1})
    if dupes:
        raise ConfigError(f"--grid {dupes[0]}: given more than once")
    for k, values in grids:
        if isinstance(values, str | bytes) or not list(values):
            raise ConfigError(f"--grid {k}: must be a non-empty list of values")
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(list(v) for _, v in grids))]


def point_keys(points: Sequence[Mapping[str, Any]]) -> list[str]:
    """The grid keys of ``points``: every point must set the same keys (ConfigError)."""
    if not points:
        raise ConfigError("--grid: give at least one dotted.key=[v1, v2, ...]")
    keys = list(points[0])
    if not keys:
        raise ConfigError("points: each point sets at least one scenario key")
    for p in points[1:]:
        if set(p) != set(keys):
            raise ConfigError(f"points: every point sets the same keys {keys}, got {list(p)}")
    return keys


def run_overrides(grids: Sequence[Grid], sets: Sequence[str] = (), seeds: int | None = None,
                  points: Sequence[Mapping[str, Any]] | None = None
                  ) -> list[tuple[dict[str, Any], list[str]]]:
    """Every run's grid point and overrides, in run order (no scenario loaded yet): the cross
    product of ``grids`` (or the explicit ``points``, e.g. coupled values), each repeated
    with force_sensor.seed = 0 .. seeds-1 if ``seeds`` is given (ConfigError naming the
    grid key or option)."""
    if points is None:
        points = grid_points(grids)
    elif grids:
        raise ConfigError("points: give either grids (a cross product) or points, not both")
    keys = point_keys(points)
    if seeds is not None:
        if SEED_KEY in keys:
            raise ConfigError(f"--grid {SEED_KEY}: conflicts with --seeds")
        if any(s.split("=", 1)[0].strip() == SEED_KEY for s in sets):
            raise ConfigError(f"--set {SEED_KEY}: conflicts with --seeds")
    planned = []
    for point, seed in itertools.product(points, [None] if seeds is None else range(seeds)):
        overrides = list(sets) + [f"{k}={format_value(point[k])}" for k in keys]
        if seed is not None:
            overrides.append(f"{SEED_KEY}={seed}")
        planned.append(({k: point[k] for k in keys}, overrides))
    return planned


def plan_runs(scenario: str, grids: Sequence[Grid], sets: Sequence[str] = (),
              seeds: int | None = None, duration: float | None = None,
              points: Sequence[Mapping[str, Any]] | None = None) -> tuple[list[RunSpec], Any]:
    """Every run of the sweep (:func:`run_overrides`), each scenario loaded and checked
    (ConfigError on the first bad one). Returns the runs and the first run's scenario."""
    planned = run_overrides(grids, sets, seeds, points)
    width = max(3, len(str(len(planned) - 1)))
    runs, first = [], None
    for i, (point, overrides) in enumerate(planned):
        s = load_scenario(scenario, overrides)  # raises ConfigError naming the key
        set_duration(s, duration)
        if first is None:
            first = s
        runs.append(RunSpec(i, f"run{i:0{width}d}", point, int(s.force_sensor.seed),
                            overrides))
    return runs, first


def check_options(workers: int | None = None, seeds: int | None = None,
                  duration: float | None = None, run_timeout: float | None = None,
                  metric: str | None = None) -> None:
    """The sweep's own options, checked before any work (ConfigError naming the option)."""
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ConfigError(f"--workers: must be >= 1, got {workers}")
    if seeds is not None and not (isinstance(seeds, int) and seeds >= 1):
        raise ConfigError(f"--seeds: must be >= 1, got {seeds}")
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"--duration: must be > 0, got {duration}")
    if run_timeout is not None and not (math.isfinite(run_timeout) and run_timeout > 0):
        raise ConfigError(f"--run-timeout: must be a number of seconds > 0, got {run_timeout}")
    if metric is not None and not any(metric in m for m in METRICS_BY_ARM.values()):
        check_metric(metric, "planar")


def check_metric(metric: str | None, arm: str) -> None:
    """A --metric that the summaries of ``arm``'s runs hold (ConfigError naming it)."""
    if metric is not None and metric not in METRICS_BY_ARM[arm]:
        raise ConfigError(f"--metric {metric}: not a summary metric of the {arm} arm; "
                          "allowed: " + ", ".join(METRICS_BY_ARM[arm]))


def default_metric(first) -> str:
    """The figure's metric (DEFAULT_METRICS of the first run's arm): the steady force with an
    environment, else the path error."""
    force, path = DEFAULT_METRICS[first.arm]
    return force if first.environment.kind != "none" else path
