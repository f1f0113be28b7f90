"""Helpers for a user's own pytest files: a scenario's diagram with a fresh context, a run to a
time, and assertions on the force band, the path error and the bounds with clear messages.

    from mpfc_drake.testing import assert_force_band, assert_within_bounds, build_rig

    def test_circle_presses_ten_newtons():
        rig = build_rig("circle_force", ["controller.solver=rti"])
        run = rig.run_to(1.0)
        assert_force_band(run, 9.0, 11.0, after_s=0.6)
        assert_within_bounds(run)

A :class:`Rig` is the diagram the scenario's stack builds (mpfc_drake.stack: make_diagram,
for either arm) with a Simulator on a
context of its own: ``rig.fresh()`` gives another Simulator and default context on the same
diagram (building is the slow part: a module-scoped fixture builds once, each test takes a
fresh one), ``rig.set_random_context(generator)`` draws the scenario's randomization into
it. Both arms are served: the force is the exerted force along the admittance direction
(planar, (4.23)) or along the surface's outward normal (seven joints).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.common import RandomGenerator

from mpfc_drake.config import load_any_scenario
from mpfc_drake.stack import stack_of


@dataclass
class RunRecord:
    """A run's log (the fields of mpfc_drake/log.py) and the signals the assertions read."""

    scenario: object
    log: dict
    t: np.ndarray
    """Row times [s]."""
    force: np.ndarray
    """Force on the tool along the pressing direction [N] per row."""
    path_error: np.ndarray
    """Distance of the tool from the (admittance-shifted) path [m] per row."""
    limit_ratio: dict[str, np.ndarray] = field(default_factory=dict)
    """Per row, the worst joint's |value| / bound: position, velocity, torque [1]."""


class Rig:
    """A built scenario diagram, its Simulator and a context of its own (module docstring)."""

    def __init__(self, scenario, parts):
        self.scenario, self.parts = scenario, parts
        self.stack = stack_of(scenario)
        self.diagram = parts.diagram
        self.period = scenario.controller.period
        self.simulator = None
        self.fresh_context()

    @property
    def context(self):
        """The root context the runs advance."""
        return self.simulator.get_mutable_context()

    def fresh_context(self) -> Rig:
        """A new Simulator on a fresh default context (the scenario's start)."""
        from mpfc_drake.runner import make_simulator

        self.simulator = make_simulator(self.diagram, self.scenario, initialize=False)
        self._started = False
        return self

    def fresh(self) -> Rig:
        """Another Rig on the same diagram with its own default context."""
        return Rig(self.scenario, self.parts)

    def set_random_context(self, generator: RandomGenerator) -> Rig:
        """Draw the context's random state (the scenario's ``robot.initial_q_offset``) from
        ``generator`` (Drake's SetRandomContext), before a run."""
        if self.context.get_time() != 0.0 or self._started:
            raise RuntimeError("set_random_context: the run has started; take rig.fresh()")
        self.diagram.SetRandomContext(self.context, generator)
        return self

    def run_to(self, t_s: float) -> RunRecord:
        """Advance to ``t_s`` [s] (a whole number of controller periods, rounded) and return
        the log so far: one row a period up to t_s (the last row's sampled values need one
        period more, so the simulation runs to t_s + period)."""
        steps = int(round(t_s / self.period))
        if steps < 1:
            raise ValueError(f"run_to: t_s must be at least one period ({self.period} s), "
                             f"got {t_s}")
        self._started = True
        self.simulator.AdvanceTo((steps + 1) * self.period)
        return self.record()

    def record(self) -> RunRecord:
        """The log of the run so far (RunRecord)."""
        log = self.stack.collect_log(self.parts, self.simulator.get_context())
        signals = self.stack.signals(log, self.scenario, self.parts)
        return RunRecord(self.scenario, log, log["t"], signals.force, signals.path_error,
                         signals.limit_ratio)


def build_rig(scenario, overrides: Sequence[str] = ()) -> Rig:
    """A :class:`Rig` of ``scenario``: a name of diagrams/ or a file path (read with
    ``overrides``), or a loaded Scenario / Scenario (then no overrides)."""
    if isinstance(scenario, str):
        scenario = load_any_scenario(scenario, list(overrides))
    elif overrides:
        raise ValueError("build_rig: overrides apply to a scenario name or file, not to a "
                         "loaded scenario")
    return Rig(scenario, stack_of(scenario).build(scenario))


def _after(run: RunRecord, after_s: float, what: str) -> np.ndarray:
    rows = run.t >= after_s
    if not rows.any():
        raise AssertionError(f"{what}: the run ({run.t[-1] if len(run.t) else 0:.3f} s) has "
                             f"no row after {after_s:g} s")
    return rows


def assert_force_band(run: RunRecord, low_N: float, high_N: float, after_s: float = 0.0
                      ) -> None:
    """Every row's force from ``after_s`` [s] on lies in [low_N, high_N]."""
    rows = _after(run, after_s, "force band")
    f, t = run.force[rows], run.t[rows]
    bad = np.flatnonzero((f < low_N) | (f > high_N) | ~np.isfinite(f))
    if bad.size:
        i = bad[np.argmax(np.abs(f[bad] - 0.5 * (low_N + high_N)))]
        raise AssertionError(
            f"force left [{low_N:g}, {high_N:g}] N after {after_s:g} s: {f[i]:.4g} N at "
            f"t = {t[i]:.3f} s ({bad.size} of {f.size} rows outside; first at "
            f"t = {t[bad[0]]:.3f} s)")


def assert_path_error_below(run: RunRecord, max_m: float, after_s: float = 0.1) -> None:
    """Every row's path error from ``after_s`` [s] on is at most ``max_m`` [m]."""
    rows = _after(run, after_s, "path error")
    e, t = run.path_error[rows], run.t[rows]
    if not np.all(np.isfinite(e)) or e.max() > max_m:
        i = int(np.nanargmax(np.where(np.isfinite(e), e, np.inf)))
        raise AssertionError(f"path error above {max_m:g} m after {after_s:g} s: "
                             f"{e[i]:.4g} m at t = {t[i]:.3f} s "
                             f"({int(np.sum(~(e <= max_m)))} of {e.size} rows)")


def assert_within_bounds(run: RunRecord, margin: float = 1.0) -> None:
    """Joint positions, velocities and torques within ``margin`` times their bounds
    (planar: controller.q_bound, v_bound, u_bound; seven joints: the URDF's limits)."""
    for name, ratio in run.limit_ratio.items():
        if not np.all(np.isfinite(ratio)) or ratio.max() > margin:
            i = int(np.nanargmax(np.where(np.isfinite(ratio), ratio, np.inf)))
            raise AssertionError(f"joint {name} reached {ratio[i]:.4g} x its bound (allowed "
                                 f"{margin:g}) at t = {run.t[i]:.3f} s")
