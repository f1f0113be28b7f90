"""A randomized robustness campaign of both arms: ``mpfc-drake campaign``.

The draw (draw_runs, reproducible from the seed): run i is the seven-joint arm
(lwr7_table_binormal) when i % LWR7_EVERY == LWR7_EVERY - 1, else the planar arm
(circle_force); the environment stiffness log-uniform in STIFFNESS_RANGE_N_PER_M, the
force-sensor delay 0..MAX_DELAY_STEPS samples, the noise in [0, 2] N, the desired force in
[2, 12] N, the admittance mass 1 or 2 kg, and one case of CASES: no fault; one fault of each
kind (FaultConfig: contact_loss, sensor_dropout, force_spike of 100, 300 or 1000 N of
either sign on one axis, solver_failure); a start near or inside the stiff wall (planar:
environment.surface_offset within WALL_START_M; the seven-joint start is on its table
already); or 2-3 overlapping faults of different kinds. Every fault ends at least RECOVERY_S
before the run's last second.

Each run's overrides (CampaignRun.overrides) are simulated in a worker process (a native
crash fails its own row only) and judged (judge) without a margin on any bound:

- crashed: a Python exception other than ConfigError, or the worker died;
- refused: a ConfigError before the run starts (it says why);
- bound violation: planar |q|, |q'|, |u| over controller.q_bound / v_bound / u_bound, or a
  seven-joint joint_*_ratio_max (URDF limits) or commanded_torque_ratio_max over 1;
- goal held: status ok (metrics.run_status), cross-checked independently of the status on
  the log: the mean force over the last second within the status's band of F_d and every
  bound held (a run that says ok but misses that is a failure);
- degraded: the status with its reasons (it says why).

A run fails only when it crashed, violated a bound or said ok while it missed its goal. A
fault run's recovery_s (the force's 0.25 s moving mean back within 5 % of F_d after its last
fault ends, and staying) is recorded, not judged. Rows go to DIR/campaign.csv as they finish.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mpfc_drake.config import FAULT_KINDS, ConfigError
from mpfc_drake.metrics import FORCE_BAND_FRACTION, FORCE_BAND_N

#: The scenario each arm runs.
ARM_SCENARIOS = {"planar": "circle_force", "lwr7": "lwr7_table_binormal"}
#: One run in LWR7_EVERY is the seven-joint arm (its runs take 2-5 times as long).
LWR7_EVERY = 3
#: The draws' ranges: stiffness [N/m] (log-uniform), delay [samples], noise [N], F_d [N].
STIFFNESS_RANGE_N_PER_M = (10.0, 1e7)
MAX_DELAY_STEPS = 10
NOISE_RANGE_N = (0.0, 2.0)
DESIRED_FORCE_RANGE_N = (2.0, 12.0)
ADMITTANCE_MASSES_KG = (1.0, 2.0)
#: A force_spike's size [N] (either sign, on one axis of the measured force).
SPIKE_MAGNITUDES_N = (100.0, 300.0, 1000.0)
#: wall_start: the planar environment.surface_offset [m] (< 0: the start at rest is inside
#: the wall by that much).
WALL_START_M = (-1e-3, 1e-3)
CASES = ("none", *FAULT_KINDS, "wall_start", "overlapping")
#: The cases the seven-joint arm draws (its start is on the table: no wall_start).
LWR7_CASES = tuple(c for c in CASES if c != "wall_start")
FAULT_START_S = 0.5  # the earliest fault start [s] (the contact settled)
FAULT_DURATION_S = (0.05, 0.3)  # a fault's length [s]
FAULT_SPAN_S = 2 * FAULT_DURATION_S[1]
"""The longest an overlapping group lasts [s]: each later fault starts inside the first."""
BOUND_MARGIN = 1.0  # no margin: a ratio over 1 is a bound violation
FORCE_TOL = 0.05  # recovery_s: back within this fraction of F_d
RECOVERY_S = 0.5  # every fault ends at least this long before the last second
RECOVERY_WINDOW_S = 0.25  # the force's moving mean over this window is what recovery_s tracks
MIN_DURATION_S = FAULT_START_S + FAULT_SPAN_S + RECOVERY_S + 1.0
"""Shortest run [s] (--duration): the earliest fault start, the longest group of faults, the
recovery and the last second (the force goal) fit in it."""
#: judge()'s outcomes; the first three are failures.
OUTCOMES = ("crashed", "bound violation", "ok but missed its goal", "no status or reason",
            "refused", "goal held", "degraded")
FAILURES = OUTCOMES[:4]


@dataclass(frozen=True)
class FaultDraw:
    """One drawn fault (a FaultConfig of the scenario): kind, window [s], spike [N]."""

    kind: str
    start_s: float
    duration_s: float
    value_N: tuple[float, ...] = ()

    def yaml(self) -> str:
        v = f", value: [{', '.join(repr(x) for x in self.value_N)}]" if self.value_N else ""
        return f"{{kind: {self.kind}, start: {self.start_s!r}, duration: {self.duration_s!r}{v}}}"

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


@dataclass(frozen=True)
class CampaignRun:
    """One randomized run's draw."""

    index: int
    arm: str
    stiffness_N_per_m: float
    delay_steps: int
    noise_std_N: float
    desired_force_N: float
    admittance_mass_kg: float
    case: str
    surface_offset_m: float = 0.0
    faults: tuple[FaultDraw, ...] = field(default=())

    @property
    def scenario(self) -> str:
        return ARM_SCENARIOS[self.arm]

    def overrides(self, duration_s: float) -> list[str]:
        """The ``--set`` overrides of its scenario that reproduce the run."""
        o = [f"environment.stiffness={self.stiffness_N_per_m!r}",
             f"force_sensor.delay_steps={self.delay_steps}",
             f"force_sensor.noise_std={self.noise_std_N!r}",
             f"force_sensor.seed={self.index}",
             f"admittance.desired_force={self.desired_force_N!r}",
             f"admittance.mass={self.admittance_mass_kg!r}",
             f"simulation.duration={duration_s!r}"]
        if self.surface_offset_m:
            o.append(f"environment.surface_offset={self.surface_offset_m!r}")
        if self.faults:
            o.append(f"faults=[{', '.join(f.yaml() for f in self.faults)}]")
        return o

    def describe_faults(self) -> str:
        """The faults as ``kind@start+duration[value]; ...`` (s, N)."""
        return "; ".join(
            f"{f.kind}@{f.start_s:.3f}+{f.duration_s:.3f}"
            + (f"[{', '.join(f'{x:g}' for x in f.value_N)}]" if f.value_N else "")
            for f in self.faults)


def _spike_value(rng: np.random.Generator, axes: int) -> tuple[float, ...]:
    value = [0.0] * axes
    value[int(rng.integers(0, axes))] = float(rng.choice([-1.0, 1.0])
                                              * rng.choice(SPIKE_MAGNITUDES_N))
    return tuple(value)


def _fault(rng: np.random.Generator, kind: str, start_s: float, axes: int) -> FaultDraw:
    return FaultDraw(kind, start_s, float(rng.uniform(*FAULT_DURATION_S)),
                     _spike_value(rng, axes) if kind == "force_spike" else ())


def draw_runs(n: int, seed: int, duration_s: float) -> list[CampaignRun]:
    """The campaign's n runs (module docstring), reproducible from ``seed``."""
    latest = duration_s - 1.0 - RECOVERY_S - FAULT_SPAN_S
    if latest < FAULT_START_S:
        raise ValueError(f"duration {duration_s} s: shorter than {MIN_DURATION_S:g} s")
    rng = np.random.default_rng(seed)
    runs = []
    for i in range(n):
        arm = "lwr7" if i % LWR7_EVERY == LWR7_EVERY - 1 else "planar"
        axes = 3 if arm == "lwr7" else 2
        case = str(rng.choice(LWR7_CASES if arm == "lwr7" else CASES))
        start = float(rng.uniform(FAULT_START_S, latest))
        faults: tuple[FaultDraw, ...] = ()
        offset = 0.0
        if case in FAULT_KINDS:
            faults = (_fault(rng, case, start, axes),)
        elif case == "overlapping":
            kinds = rng.choice(FAULT_KINDS, size=int(rng.integers(2, 4)), replace=False)
            first = _fault(rng, str(kinds[0]), start, axes)
            faults = (first, *(_fault(rng, str(k), float(rng.uniform(start, first.end_s)),
                                      axes) for k in kinds[1:]))
        elif case == "wall_start":
            offset = float(rng.uniform(*WALL_START_M))
        lo, hi = np.log10(STIFFNESS_RANGE_N_PER_M)
        runs.append(CampaignRun(
            index=i, arm=arm, stiffness_N_per_m=float(10 ** rng.uniform(lo, hi)),
            delay_steps=int(rng.integers(0, MAX_DELAY_STEPS + 1)),
            noise_std_N=float(rng.uniform(*NOISE_RANGE_N)),
            desired_force_N=float(rng.uniform(*DESIRED_FORCE_RANGE_N)),
            admittance_mass_kg=float(rng.choice(ADMITTANCE_MASSES_KG)), case=case,
            surface_offset_m=offset, faults=faults))
    return runs


def moving_mean(force: np.ndarray, period_s: float) -> np.ndarray:
    """The force's moving mean over RECOVERY_WINDOW_S, centred."""
    window = max(int(round(RECOVERY_WINDOW_S / period_s)), 1)
    return np.convolve(force, np.ones(window) / window, mode="same")


def recovery_time(t: np.ndarray, mean: np.ndarray, reference, tolerance_N: float,
                  end_s: float) -> float:
    """Time [s] after end_s until the moving mean stays within tolerance_N of reference
    (F_d), over the full windows only."""
    inside = (t >= end_s) & (t <= t[-1] - RECOVERY_WINDOW_S / 2)
    bad = inside & (np.abs(mean - reference) > tolerance_N)
    return float(max(t[bad][-1] - end_s, 0.0)) if bad.any() else 0.0


def force_band_N(desired_N: float) -> float:
    """The force goal's band [N] about F_d (metrics.run_status's)."""
    return max(FORCE_BAND_FRACTION * desired_N, FORCE_BAND_N)


def force_and_bound_ratios(result, scenario) -> tuple[np.ndarray, dict]:
    """(the exerted force along the task's force direction [N] a row, the run's largest
    ``q_over_bound``, ``v_over_bound``, ``u_over_bound`` and ``tau_over_bound``) of either
    arm's SimulationResult, from its stack's signals (the planar arm against the
    controller's bounds, tau: None; the seven-joint arm against the URDF limits, u: the
    commanded torque and tau: u + g(q), its summary's ratios)."""
    from mpfc_drake.stack import stack_of

    signals = stack_of(scenario).signals(result.log, scenario, result.parts)
    worst = {k: float(np.max(r)) for k, r in signals.limit_ratio.items()}
    s = result.summary
    return signals.force, {
        "q_over_bound": worst["position"], "v_over_bound": worst["velocity"],
        "u_over_bound": s.get("commanded_torque_ratio_max", worst.get("torque")),
        "tau_over_bound": s.get("joint_torque_ratio_max")}


def _simulate(run: CampaignRun, duration_s: float) -> dict:
    """The run's measurements from its log and summary (module docstring)."""
    from mpfc_drake.config import load_any_scenario
    from mpfc_drake.stack import stack_of

    scenario = load_any_scenario(run.scenario, run.overrides(duration_s))
    result = stack_of(scenario).simulate(scenario)
    log, s = result.log, result.summary
    force, ratios = force_and_bound_ratios(result, scenario)
    t, fd = log["t"], run.desired_force_N
    last = t >= t[-1] - 1.0
    mean_last = float(np.mean(force[last]))
    row = {"crashed": False, "refused": False, **ratios,
           "force_last_second_N": mean_last,
           "force_error_pct": float(100.0 * abs(mean_last - fd) / fd),
           "status": s.get("status"), "reasons": " | ".join(s.get("reasons", [])),
           "fallbacks": s.get("fallbacks"), "sensor_faults": s.get("sensor_faults"),
           "recovery_s": None}
    if run.faults:
        end = max(f.end_s for f in run.faults)
        mean = moving_mean(force, scenario.controller.period)
        row["recovery_s"] = recovery_time(t, mean, fd, FORCE_TOL * fd, end)
    return row


def evaluate_run(run: CampaignRun, duration_s: float) -> dict:
    """Simulate one run and measure it (in a worker process); a ConfigError is a refusal."""
    start = time.perf_counter()
    try:
        row = _simulate(run, duration_s)
    except ConfigError as e:
        row = {"crashed": False, "refused": True, "error": str(e)}
    row["wall_s"] = time.perf_counter() - start
    return row


def bound_ratio(row: dict) -> float | None:
    """The run's worst ratio to a bound (None: refused or crashed)."""
    values = [row.get(k) for k in ("q_over_bound", "v_over_bound", "u_over_bound",
                                   "tau_over_bound")]
    values = [v for v in values if v is not None]
    return max(values) if values else None


def goal_held(row: dict, desired_N: float) -> bool:
    """The cross-check, independent of the status: the mean force over the last second
    within force_band_N of F_d and every bound held."""
    ratio = bound_ratio(row)
    return bool(ratio is not None and ratio <= BOUND_MARGIN
                and abs(row["force_last_second_N"] - desired_N) <= force_band_N(desired_N))


def judge(row: dict) -> str:
    """The run's outcome (OUTCOMES, module docstring); a row with its draw's fields."""
    if row.get("crashed"):
        return "crashed"
    if row.get("refused"):
        return "refused"
    ratio = bound_ratio(row)
    if ratio is None or not ratio <= BOUND_MARGIN:
        return "bound violation"
    if row.get("status") == "ok":
        return "goal held" if goal_held(row, row["desired_force_N"]) \
            else "ok but missed its goal"
    if row.get("status") == "degraded" and row.get("reasons"):
        return "degraded"
    return "no status or reason"


COLUMNS = ("index", "arm", "case", "stiffness_N_per_m", "delay_steps", "noise_std_N",
           "desired_force_N", "admittance_mass_kg", "surface_offset_m", "faults",
           "outcome", "passed", "status", "reasons", "error", "q_over_bound",
           "v_over_bound", "u_over_bound", "tau_over_bound", "force_last_second_N",
           "force_error_pct", "goal_held", "fallbacks", "sensor_faults", "recovery_s",
           "wall_s", "overrides")


def _row(run: CampaignRun, measured: dict, duration_s: float) -> dict:
    row = {**asdict(run), "faults": run.describe_faults(), **measured,
           "overrides": " ".join(f"--set '{o}'" for o in run.overrides(duration_s))}
    row["outcome"] = judge(row)
    row["passed"] = row["outcome"] not in FAILURES
    row["goal_held"] = (goal_held(row, run.desired_force_N)
                        if not (row.get("crashed") or row.get("refused")) else None)
    return row


def run_campaign(n: int, out: Path, seed: int = 0, duration_s: float = 3.0,
                 workers: int = 2, only: list[int] | None = None) -> list[dict]:
    """Run the campaign (``only``: just those runs of the n drawn, e.g. one to reproduce);
    DIR/campaign.csv gains a row as each run finishes."""
    runs = draw_runs(n, seed, duration_s)
    if only is not None:
        runs = [runs[i] for i in sorted(set(only))]
    out.mkdir(parents=True, exist_ok=True)
    path = out / "campaign.csv"
    rows = []
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS)
        writer.writeheader()

        def record(run: CampaignRun, measured: dict) -> None:
            row = _row(run, measured, duration_s)
            writer.writerow({k: row.get(k) for k in COLUMNS})
            fh.flush()
            rows.append(row)
            pending.remove(run)

        pending = list(runs)
        while pending:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(evaluate_run, r, duration_s): r for r in pending}
                try:
                    for fut in as_completed(futures):
                        run = futures[fut]
                        try:
                            measured = fut.result()
                        except BrokenProcessPool:
                            raise
                        except Exception as e:  # a Python error fails this row only
                            measured = {"crashed": True, "error": f"{type(e).__name__}: {e}"}
                        record(run, measured)
                except BrokenProcessPool:  # a native crash: its row fails, the rest go on
                    done = {r["index"] for r in rows}
                    crashed = next(r for f, r in futures.items()
                                   if r.index not in done and f.done() and f.exception())
                    record(crashed, {"crashed": True, "error": "worker died"})
    return rows


def _ratio(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def print_table(rows: list[dict], file=None) -> None:
    """The campaign's results: one line a run, then the totals per outcome, arm and case,
    then each failure with the overrides that reproduce it."""
    file = sys.stdout if file is None else file
    print(f"{'run':>4} {'arm':>6} {'case':>14} {'k_e N/m':>9} {'d':>2} {'noise':>5} "
          f"{'F_d':>5} {'m':>3} {'q/qb':>5} {'v/vb':>5} {'u/ub':>5} {'tau/tb':>6} "
          f"{'F err%':>7} {'recov s':>7} {'wall s':>6} outcome: reasons", file=file)
    for r in sorted(rows, key=lambda r: r["index"]):
        detail = r.get("error") or r.get("reasons") or ""
        err = r.get("force_error_pct")
        rec = r.get("recovery_s")
        print(f"{r['index']:4d} {r['arm']:>6} {r['case']:>14} {r['stiffness_N_per_m']:9.3g} "
              f"{r['delay_steps']:2d} {r['noise_std_N']:5.2f} {r['desired_force_N']:5.2f} "
              f"{r['admittance_mass_kg']:3.0f} {_ratio(r.get('q_over_bound')):>5} "
              f"{_ratio(r.get('v_over_bound')):>5} {_ratio(r.get('u_over_bound')):>5} "
              f"{_ratio(r.get('tau_over_bound')):>6} "
              f"{'-' if err is None else f'{err:.3f}':>7} "
              f"{'-' if rec is None else f'{rec:.3f}':>7} {r.get('wall_s') or 0.0:6.1f} "
              f"{r['outcome']}{': ' + detail if detail else ''}", file=file)
    count = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
    arms = {a: sum(r["arm"] == a for r in rows) for a in ARM_SCENARIOS}
    ratios = [bound_ratio(r) for r in rows if bound_ratio(r) is not None]
    print(f"{len(rows)} runs ({', '.join(f'{k} {a}' for a, k in arms.items())}): "
          f"{count['crashed']} crashed, {count['bound violation']} bound violations (no "
          f"margin; the largest ratio to a bound {max(ratios, default=math.nan):.4f}), "
          f"{count['ok but missed its goal']} ok but missed its goal; "
          f"{count['goal held']} goal held, {count['degraded']} degraded saying why, "
          f"{count['refused']} refused up front; "
          f"{sum(not r['passed'] for r in rows)} failures", file=file)
    for arm in ARM_SCENARIOS:
        for case in CASES:
            sel = [r for r in rows if r["arm"] == arm and r["case"] == case]
            if sel:
                parts = ", ".join(f"{sum(r['outcome'] == o for r in sel)} {o}"
                                  for o in OUTCOMES if any(r["outcome"] == o for r in sel))
                print(f"{arm:>6} {case:>14}: {len(sel)} runs: {parts}", file=file)
    for r in sorted(rows, key=lambda r: r["index"]):
        if not r["passed"]:
            print(f"failure run {r['index']} ({r['outcome']}): mpfc-drake simulate "
                  f"{ARM_SCENARIOS[r['arm']]} {r['overrides']}", file=file)


#: ``--only``'s metavar: one or more arguments, each one run index or a comma list.
ONLY_METAVAR = "K[,K...]"


def add_only_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--only K[,K...] [K ...]`` of both campaigns (``mpfc-drake campaign``, ``mpfc-drake
    safety campaign``): the run indexes to re-run, of the ``--runs`` drawn, written either
    way, as ``--only 112,149`` or as ``--only 112 149`` (or mixed)."""
    parser.add_argument("--only", nargs="+", default=None, metavar=ONLY_METAVAR,
                        help=f"{help_text}; K,K or K K (e.g. --only 112,149 or --only 112 149)")


def parse_run_indexes(values: list[str] | None, runs: int) -> list[int] | None:
    """The sorted distinct run indexes of ``--only`` (None: not given). Raises ConfigError,
    one line naming --only, for anything but whole numbers in [0, runs - 1]."""
    if values is None:
        return None
    text = " ".join(values)
    tokens = [t for t in re.split(r"[,\s]+", text.strip()) if t]
    try:
        indexes = sorted({int(t) for t in tokens})
    except ValueError:
        indexes = []
    if not indexes or not all(0 <= k < runs for k in indexes):
        raise ConfigError(f"--only: must be run indexes K[,K...] or K [K ...] in [0, "
                         f"{runs - 1}] (the draws depend on --runs), got {text!r}")
    return indexes


def _cmd_campaign(args) -> int:
    if not (1 <= args.runs <= 100000):
        raise ConfigError(f"--runs: must be in [1, 100000], got {args.runs}")
    if not (math.isfinite(args.duration) and MIN_DURATION_S <= args.duration <= 60.0):
        raise ConfigError(f"--duration: must be in [{MIN_DURATION_S:g}, 60] s (a fault, its "
                          f"recovery and the last second), got {args.duration}")
    if not (1 <= args.workers <= 64):
        raise ConfigError(f"--workers: must be in [1, 64], got {args.workers}")
    only = parse_run_indexes(args.only, args.runs)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {out} exists and is not a folder")
    rows = run_campaign(args.runs, out, args.seed, args.duration, args.workers, only)
    print_table(rows)
    print(f"wrote {out / 'campaign.csv'}", file=sys.stderr)
    return 0 if all(r["passed"] for r in rows) else 1


def add_campaign_parser(sub) -> None:
    p = sub.add_parser("campaign", help="randomized robustness runs of both arms",
                       description="A randomized robustness campaign of both arms "
                                   "(circle_force, lwr7_table_binormal) with faults.")
    p.add_argument("--runs", type=int, default=300, help="number of runs (default 300)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws")
    p.add_argument("--duration", type=float, default=3.0, help="simulated time per run [s]")
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    add_only_argument(p, "run only these runs of the --runs drawn")
    p.add_argument("--out", required=True, help="output folder (campaign.csv)")
    p.set_defaults(func=_cmd_campaign)
