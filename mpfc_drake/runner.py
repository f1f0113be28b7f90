"""Run a built diagram of either arm with Drake's Simulator: its log, summary and run folder
(mpfc_drake.simulate.simulate: a scenario's run, through mpfc_drake.stack)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, EventStatus, System
from pydrake.systems.primitives import VectorLogSink

from mpfc_drake.assembly import DiagramParts, logged_signals
from mpfc_drake.config import ConfigError, Scenario, dump_scenario
from mpfc_drake.interrupts import InterruptSignals, signals_blocked
from mpfc_drake.log import collect_log  # noqa: F401  (the log's former home)
from mpfc_drake.out_dir import temp_prefix


@dataclass
class SimulationResult:
    """A run's log (one row per controller period, SI units), metrics and diagram handles
    (DiagramParts)."""

    log: dict[str, np.ndarray]
    summary: dict
    parts: Any
    wall_time_s: float


def make_simulator(parts: DiagramParts | Diagram, scenario,
                   initialize: bool = True) -> Simulator:
    """A Simulator of the built diagram (``parts.diagram``, or a Diagram) with the scenario's
    integrator settings (``scenario.simulation``, either arm). The
    start (the arm at rest at q0, the controller's theta at theta0) is the context's
    default. ``initialize`` False: not initialized yet (the loggers' first row is taken
    at Initialize: a SetRandomContext goes before it)."""
    simulator = Simulator(parts if isinstance(parts, Diagram) else parts.diagram)
    if scenario.simulation.plant.time_step == 0.0:  # a discrete plant: Drake's default
        ApplySimulatorConfig(scenario.simulation.simulator_config(), simulator)
    if initialize:
        simulator.Initialize()
    return simulator


def named_parts(diagram: Diagram) -> tuple[System, System, dict]:
    """The station, the controller and the loggers of a diagram a script built with
    add_station / add_controller / add_loggers (found by their names: station, controller,
    log_*: a logger a signal, or add_loggers(one_sink=True)'s one), for either arm."""
    names = {s.get_name(): s for s in diagram.GetSystems()}
    if "station" not in names or "controller" not in names:
        raise ValueError("simulate: the diagram needs the systems named 'station' and "
                         "'controller' (add_station, add_controller)")
    loggers = {}
    for n, s in names.items():  # a logger a signal (log_<name>), or one for all (one_sink)
        if n.startswith("log_") and isinstance(s, VectorLogSink):
            if hasattr(s, "logged_signals"):
                loggers.update(logged_signals(s))
            else:
                loggers[n[len("log_"):]] = s
    if "state" not in loggers:
        raise ValueError("simulate: the diagram has no loggers (add_loggers)")
    return names["station"], names["controller"], loggers


def diagram_parts(diagram: Diagram) -> DiagramParts:
    """The handles of a diagram of either arm a script built (named_parts)."""
    return DiagramParts(diagram, *named_parts(diagram))




def run_built(scenario, parts, collect: Callable[[Any, Any], dict],
              metrics: Callable[[dict], dict], duration: float | None = None,
              progress: bool = False) -> SimulationResult:
    """Run ``duration`` [s] (default scenario.duration_s) of a built diagram of either arm
    (``parts``: its ``diagram`` and ``meshcat_visualizer``) to one period past its last row,
    and return its log ``collect(parts, context)`` and summary (run_summary of
    ``metrics(log)``)."""
    duration = scenario.duration_s if duration is None else duration
    simulator = make_simulator(parts.diagram, scenario)
    period = scenario.controller.period
    # End one period past the last row so the last row's sampled values exist (see collect_log).
    steps = int(round(duration / period))
    wall, interrupted = run_periods(simulator, parts.diagram, steps, period,
                                    parts.meshcat_visualizer, progress, scenario.name)
    if not interrupted:
        assert abs(simulator.get_context().get_time() - (steps + 1) * period) < 1e-9
    log = collect(parts, simulator.get_context())
    summary = run_summary(log, scenario.name, wall, interrupted, lambda: metrics(log))
    return SimulationResult(log, summary, parts, wall)


def run_summary(log: dict, name: str, wall_s: float, interrupted: bool,
                metrics: Callable[[], dict]) -> dict:
    """A run's summary.json: ``metrics()`` once the log has two samples (else the sample
    count: a run interrupted that early has no metrics), with the wall time [s], the
    real-time factor and whether it was interrupted."""
    n = len(log["t"])
    summary = metrics() if n >= 2 else {"scenario": name, "steps": int(n)}
    summary["wall_time_s"] = wall_s
    summary["real_time_factor"] = float(log["t"][-1] / wall_s) if wall_s > 0 and n else None
    summary["interrupted"] = interrupted
    if interrupted and summary.get("status") is not None:
        summary["status"] = "degraded"
        summary["reasons"] = [*summary.get("reasons", []), "interrupted before its end"]
    return summary


def run_periods(simulator: Simulator, diagram: Diagram, steps: int, period: float,
                visualizer=None, progress: bool = False, name: str = "") -> tuple[float, bool]:
    """advance_periods with the run's Meshcat recording (``visualizer``: Drake's
    MeshcatVisualizer, or None) and a progress bar on stderr (``progress``) named ``name``,
    for either arm's run. Returns (wall time [s], interrupted)."""
    if visualizer is not None:
        visualizer.StartRecording()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=name, leave=False)
    wall, interrupted = advance_periods(simulator, diagram, steps, period,
                                        None if bar is None else bar.update)
    if bar is not None:
        with contextlib.suppress(OSError):  # a terminal gone (SIGHUP) must not lose the run
            bar.close()
    if visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
    return wall, interrupted


def advance_periods(simulator: Simulator, diagram: Diagram, steps: int, period: float,
                    on_chunk: Callable[[int], None] | None = None) -> tuple[float, bool]:
    """AdvanceTo one period past ``steps`` periods (so that the last row's sampled values
    exist, see collect_log), in up to 100 chunks whose end times are derived from integers
    (not accumulated); the first SIGINT (or signal of the command's InterruptSignals) ends
    the run at the end of the current integrator step, the log so far kept.
    ``on_chunk(n)``: after each chunk, n more periods done. Returns (wall time [s],
    interrupted)."""
    chunks = max(1, min(100, steps // 10))
    done = 0

    def stop_at_next_step() -> None:
        """Called by the signal handler (which runs inside the next Python callback of
        AdvanceTo, e.g. a sampler's update): a monitor that ends AdvanceTo at the end of the
        current integrator step. Installed only then, so that no Python runs after every
        step of an uninterrupted run (a monitor a step: ~9 us a period)."""
        simulator.set_monitor(lambda _: EventStatus.ReachedTermination(
            diagram, "interrupted"))

    start = time.perf_counter()
    # a command's handlers (mpfc-drake simulate: SIGTERM and SIGHUP too), else SIGINT's here
    outer = InterruptSignals.active() \
        if threading.current_thread() is threading.main_thread() else None
    own = InterruptSignals((signal.SIGINT,)) if outer is None else contextlib.nullcontext()
    with own, (outer or own).stopping(stop_at_next_step) as interrupt:
        for i in range(1, chunks + 1):
            k = (steps + 1) * i // chunks
            simulator.AdvanceTo(k * period)
            if interrupt.is_set():
                break
            if on_chunk is not None:
                on_chunk(min(k, steps) - done)
                done = min(k, steps)
        simulator.clear_monitor()
    return time.perf_counter() - start, interrupt.is_set()


def strict_json(value):
    """``value`` with every non-finite float replaced by None (JSON null), recursively."""
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def dumps_summary(summary: dict) -> str:
    """summary.json's text: strict JSON (null, never NaN or Infinity)."""
    return json.dumps(strict_json(summary), indent=2, allow_nan=False)


def _refuse_link(out: FsPath, out_dir, key: str) -> None:
    """A symbolic link as the output folder: the write renames a folder onto DIR, which
    would replace the link, not fill its target."""
    if out.is_symlink():
        target = os.readlink(out)
        state = "" if out.exists() else ", which does not exist"
        raise ConfigError(f"{key}: {out_dir} is a symbolic link (to {target}{state}); give "
                          "the folder itself")


def check_out_dir(out_dir: str | os.PathLike, overwrite: bool = False,
                  key: str = "--out", marker: str = "summary.json",
                  allow_link: bool = False) -> FsPath:
    """Check before any work that ``out_dir`` can receive a run: not a file, empty or absent
    (or, with ``overwrite``, an earlier output: it holds ``marker`` and is not the working
    folder or one of its parents), not a symbolic link (unless ``allow_link``: an output
    written through the link, not renamed onto it), and a writable folder beside it (for the
    temporary one)."""
    out = FsPath(out_dir).absolute()
    if not allow_link:
        _refuse_link(out, out_dir, key)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{key}: must be a folder, got the existing file {out_dir}")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ConfigError(f"{key}: {out_dir} exists and is not empty; give --overwrite to "
                              "replace it whole")
        cwd = FsPath.cwd().resolve()
        if out.resolve() == cwd or out.resolve() in cwd.parents:
            raise ConfigError(f"{key}: --overwrite would replace the working folder {out_dir}")
        if not (out / marker).is_file():
            raise ConfigError(f"{key}: --overwrite replaces only an earlier output (with "
                              f"{marker}); {out_dir} has none")
    ancestor = out.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"{key}: {ancestor} is a file, not a folder")
    try:  # as root, os.access says yes to a read-only folder: try it
        os.rmdir(tempfile.mkdtemp(prefix=".probe-", dir=ancestor))
    except OSError as e:
        raise ConfigError(f"{key}: cannot write in {ancestor} ({e.strerror})") from None
    return out


def save_result(result: SimulationResult, scenario: Scenario, out_dir: str | os.PathLike,
                extra_files: dict[str, bytes] | None = None,
                writers: Iterable[Callable[[FsPath], object]] = (),
                overwrite: bool | None = None) -> FsPath:
    """Write DIR/log.npz, DIR/summary.json, DIR/scenario.yaml, ``extra_files`` and what each
    of ``writers(folder)`` writes (figures) into a temporary folder beside DIR, then rename
    it into place whole: DIR holds either the old run or the new one, never a mix. An
    existing non-empty DIR is replaced with ``overwrite=True``; by default (None) only if it
    is an earlier run (holds summary.json); never with ``overwrite=False``. A symbolic link
    as DIR is refused before anything is written. The two renames that swap an earlier run
    for the new one are not cut apart by a signal (signals_blocked)."""
    out = FsPath(os.path.abspath(out_dir))
    _refuse_link(out, out_dir, "--out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = FsPath(tempfile.mkdtemp(prefix=temp_prefix(out, "tmp"), dir=out.parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700
        np.savez(tmp / "log.npz", **result.log)
        (tmp / "summary.json").write_text(dumps_summary(result.summary) + "\n")
        (tmp / "scenario.yaml").write_text(dump_scenario(scenario))
        for name, content in (extra_files or {}).items():
            (tmp / name).write_bytes(content)
        for write in writers:
            write(tmp)
        if out.is_dir() and any(out.iterdir()):
            earlier_run = (out / "summary.json").is_file()
            if not (overwrite or (overwrite is None and earlier_run)):
                raise ConfigError(f"--out: {out_dir} exists and is not empty (and is not an "
                                  "earlier run); give --overwrite")
            with signals_blocked():
                old = FsPath(tempfile.mkdtemp(prefix=temp_prefix(out, "old"), dir=out.parent))
                try:
                    os.replace(out, old)  # onto the empty placeholder
                except BaseException:
                    os.rmdir(old)
                    raise
                try:
                    os.replace(tmp, out)
                except BaseException:
                    os.replace(old, out)  # the earlier run back in place
                    raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)  # also onto an empty folder
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return FsPath(out_dir)
