"""Run a scenario: build its diagram, simulate with Drake's Simulator, return the log."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path as FsPath

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from mpfc_drake.config import Scenario, dump_scenario
from mpfc_drake.diagram import DiagramParts, make_diagram
from mpfc_drake.metrics import summarize
from mpfc_drake.systems.controller_base import DIAGNOSTICS


@dataclass
class SimulationResult:
    """A run's log (one row per controller period, SI units), metrics and diagram handles."""

    log: dict[str, np.ndarray]
    summary: dict
    parts: DiagramParts
    wall_time_s: float


def make_simulator(parts: DiagramParts, scenario: Scenario) -> Simulator:
    """A Simulator with the arm at rest at q0 and the controller's theta at theta0."""
    simulator = Simulator(parts.diagram)
    context = simulator.get_mutable_context()
    plant_context = parts.plant.GetMyMutableContextFromRoot(context)
    parts.plant.SetPositions(plant_context, parts.q0)
    parts.plant.SetVelocities(plant_context, np.zeros(2))
    ctrl_context = parts.controller.GetMyMutableContextFromRoot(context)
    parts.controller.set_initial_reference(ctrl_context, [parts.theta0, 0.0, 0.0, 0.0])
    parts.controller.initialize_context(ctrl_context, parts.q0, parts.theta0)
    sim = scenario.simulation
    if sim.plant_time_step == 0.0:
        ResetIntegratorFromFlags(simulator, sim.integrator, sim.max_step)
        integrator = simulator.get_mutable_integrator()
        if integrator.get_fixed_step_mode() is False:
            integrator.set_target_accuracy(sim.accuracy)
    simulator.Initialize()
    return simulator


def collect_log(parts: DiagramParts, context) -> dict[str, np.ndarray]:
    """Rows k = 0..K-1 at t_k = k * period.

    Physical signals (q, v, y, f_contact) are those at t_k. Sampled signals (v_est, u, the
    reference, diagnostics, f_measured) are the values their blocks latched at t_k: a
    logger publishes at t_k before the updates at t_k, so they come from its row k+1.
    """
    data = {n: lg.FindLog(context) for n, lg in parts.loggers.items()}
    times = data["state"].sample_times()
    K = len(times) - 1
    phys = {n: d.data()[:, :K].T for n, d in data.items()}
    samp = {n: d.data()[:, 1:K + 1].T for n, d in data.items()}
    diag = samp["diagnostics"]
    optional = {n: samp[n][:, 0] for n in ("k_hat", "s_hat") if n in samp}  # adaptive only
    return optional | {
        "t": times[:K].copy(),
        "q": phys["state"][:, :2],
        "v": phys["state"][:, 2:],
        "v_est": samp["x_est"][:, 2:],
        "u": samp["u"],
        "y": phys["y"],
        "theta": samp["reference"][:, 0],
        "theta_dot": samp["reference"][:, 1],
        "gamma": samp["reference"][:, 2],
        "gamma_dot": samp["reference"][:, 3],
        "f_contact": phys["f_contact"],
        "f_measured": samp["f_measured"],
        "solve_time": diag[:, DIAGNOSTICS.index("solve_time")],
        "solver_ok": diag[:, DIAGNOSTICS.index("solver_ok")],
        "cost": diag[:, DIAGNOSTICS.index("cost")],
        "iterations": diag[:, DIAGNOSTICS.index("iterations")],
        "fallback_count": diag[:, DIAGNOSTICS.index("fallbacks")],
        "saturated_count": diag[:, DIAGNOSTICS.index("saturated")],
        "feedback_time": diag[:, DIAGNOSTICS.index("feedback_time")],
        "qp_path": diag[:, DIAGNOSTICS.index("qp_path")],
    }


def simulate(scenario: Scenario, duration: float | None = None, progress: bool = False,
             meshcat=None, parts: DiagramParts | None = None) -> SimulationResult:
    """Simulate ``scenario`` for ``duration`` seconds (default: simulation.duration)."""
    duration = scenario.simulation.duration if duration is None else duration
    parts = parts or make_diagram(scenario, meshcat=meshcat)
    simulator = make_simulator(parts, scenario)
    period = scenario.controller.period
    # End one period past the last row so the last row's sampled values exist (see collect_log).
    steps = int(round(duration / period))
    t_end = (steps + 1) * period
    if meshcat is not None:
        parts.meshcat_visualizer.StartRecording()
    start = time.perf_counter()
    chunks = max(1, min(100, steps // 10))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=scenario.name, leave=False)
    done = 0
    for i in range(1, chunks + 1):
        k = (steps + 1) * i // chunks
        simulator.AdvanceTo(k * period)  # event times derived from integers, not accumulated
        if bar is not None:
            bar.update(min(k, steps) - done)
            done = min(k, steps)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    if meshcat is not None:
        parts.meshcat_visualizer.StopRecording()
        parts.meshcat_visualizer.PublishRecording()
    assert abs(simulator.get_context().get_time() - t_end) < 1e-9
    log = collect_log(parts, simulator.get_context())
    summary = summarize(log, scenario, parts.direction)
    summary["wall_time_s"] = wall
    summary["real_time_factor"] = float(duration / wall) if wall > 0 else None
    return SimulationResult(log, summary, parts, wall)


def save_result(result: SimulationResult, scenario: Scenario, out_dir: str | os.PathLike,
                extra_files: dict[str, bytes] | None = None) -> FsPath:
    """Write DIR/log.npz, DIR/summary.json and DIR/scenario.yaml; files are written in a
    temporary folder beside DIR and moved into place, so nothing is half-written."""
    out = FsPath(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = FsPath(tempfile.mkdtemp(prefix=".tmp-", dir=out.parent))
    try:
        np.savez(tmp / "log.npz", **result.log)
        (tmp / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        (tmp / "scenario.yaml").write_text(dump_scenario(scenario))
        for name, content in (extra_files or {}).items():
            (tmp / name).write_bytes(content)
        out.mkdir(parents=True, exist_ok=True)
        for f in tmp.iterdir():
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
