"""A randomized robustness campaign of circle_force: ``mpfc-drake campaign``.

Each run draws the environment stiffness log-uniformly in [1e3, 1e6] N/m, the force-sensor
delay in 0..10 samples, the noise in [0, 2] N, the desired force in [2, 12] N and the
admittance mass 1 or 2 kg; one run in five gets one random fault (FaultConfig) that ends
before the run's last second. Per run it records crashes, the largest |q|, |v|, |u| over
their bounds, the mean force over the last second against F_d, and the time the force (its
0.25 s moving mean) takes to come back within 5 % after the fault. A fault run that misses
5 % of F_d 0.5 s after the fault is also simulated without its fault (its fault-free twin:
same draws, same noise samples): when even the twin's moving mean does not stay within 5 %
of F_d (the twin's recovery_s beyond RECOVERY_S: noise, or the bounces of a delayed loop on
a stiff wall), the fault run is judged against the twin's band instead: its moving mean's
deviation from F_d back within the twin's largest deviation after the deadline plus 5 % of
F_d (recovery_vs_twin_s). The band, not the twin's moving mean sample by sample: a fault
shifts the phase of the bounces, which the loop never makes up (a time-aligned comparison
with the twin would judge the phase). Runs go to
worker processes, so a native crash fails its own row only; rows are written to
DIR/campaign.csv as they finish.
"""

from __future__ import annotations

import csv
import math
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from mpfc_drake.config import FAULT_KINDS, ConfigError
from mpfc_drake.run_indexes import add_only_argument, parse_run_indexes

BOUND_MARGIN = 1.05  # |q|, |v|, |u| may exceed their bounds by at most 5 %
FORCE_TOL = 0.05  # relative force error allowed over the last second and after a fault
RECOVERY_S = 0.5  # the force is back within FORCE_TOL this long after a fault ends
RECOVERY_WINDOW_S = 0.25  # the force's moving mean over this window is what must be back
MIN_DURATION_S = 0.8 + 0.3 + RECOVERY_S + 1.0
"""Shortest run [s] (--duration): draw_runs' earliest fault start (0.8 s) and longest fault
(0.3 s), the recovery and the last second (the mean force) fit in it."""


@dataclass
class CampaignRun:
    """One randomized run's draw."""

    index: int
    stiffness_N_per_m: float
    delay_steps: int
    noise_std_N: float
    desired_force_N: float
    admittance_mass_kg: float
    fault: str
    fault_start_s: float
    fault_duration_s: float

    def overrides(self, duration_s: float) -> list[str]:
        o = [f"environment.stiffness={self.stiffness_N_per_m!r}",
             f"force_sensor.delay_steps={self.delay_steps}",
             f"force_sensor.noise_std={self.noise_std_N!r}",
             f"force_sensor.seed={self.index}",
             f"admittance.desired_force={self.desired_force_N!r}",
             f"admittance.mass={self.admittance_mass_kg!r}",
             f"simulation.duration={duration_s!r}"]
        if self.fault != "none":
            o.append(f"faults=[{{kind: {self.fault}, start: {self.fault_start_s!r}, "
                     f"duration: {self.fault_duration_s!r}}}]")
        return o


def draw_runs(n: int, seed: int, duration_s: float) -> list[CampaignRun]:
    """The campaign's runs, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    runs = []
    for i in range(n):
        fault = str(rng.choice(FAULT_KINDS)) if i % 5 == 4 else "none"
        start = float(rng.uniform(0.8, duration_s - 1.0 - RECOVERY_S - 0.3))
        runs.append(CampaignRun(
            index=i, stiffness_N_per_m=float(10 ** rng.uniform(3.0, 6.0)),
            delay_steps=int(rng.integers(0, 11)), noise_std_N=float(rng.uniform(0.0, 2.0)),
            desired_force_N=float(rng.uniform(2.0, 12.0)),
            admittance_mass_kg=float(rng.choice([1.0, 2.0])), fault=fault,
            fault_start_s=start if fault != "none" else 0.0,
            fault_duration_s=float(rng.uniform(0.05, 0.3)) if fault != "none" else 0.0))
    return runs


def moving_mean(force: np.ndarray, period_s: float) -> np.ndarray:
    """The force's moving mean over RECOVERY_WINDOW_S, centred."""
    window = max(int(round(RECOVERY_WINDOW_S / period_s)), 1)
    return np.convolve(force, np.ones(window) / window, mode="same")


def recovery_time(t: np.ndarray, mean: np.ndarray, reference, tolerance_N: float,
                  end_s: float) -> float:
    """Time [s] after end_s until the moving mean stays within tolerance_N of reference
    (F_d, or the twin's moving mean), over the full windows only."""
    inside = (t >= end_s) & (t <= t[-1] - RECOVERY_WINDOW_S / 2)
    bad = inside & (np.abs(mean - reference) > tolerance_N)
    return float(max(t[bad][-1] - end_s, 0.0)) if bad.any() else 0.0


def twin_band(t: np.ndarray, mean_twin: np.ndarray, desired_N: float, end_s: float) -> float:
    """The fault-free twin's largest deviation [N] of its moving mean from F_d, from
    RECOVERY_S after the fault's end to the last full window."""
    inside = (t >= end_s + RECOVERY_S) & (t <= t[-1] - RECOVERY_WINDOW_S / 2)
    return float(np.max(np.abs(mean_twin[inside] - desired_N))) if inside.any() else 0.0


def _simulate(run: CampaignRun, duration_s: float):
    """(t, exerted force (4.23), log, controller config) of one run."""
    from mpfc_drake.config import load_scenario
    from mpfc_drake.metrics import exerted_force
    from mpfc_drake.simulate import simulate

    scenario = load_scenario("circle_force", run.overrides(duration_s))
    result = simulate(scenario)
    log = result.log
    return (log["t"], exerted_force(log, result.parts.direction), result,
            scenario.controller)


def evaluate_run(run: CampaignRun, duration_s: float) -> dict:
    """Simulate one run (and a fault run's fault-free twin) and measure it (in a worker
    process)."""
    t, force, result, c = _simulate(run, duration_s)
    log = result.log
    fd = run.desired_force_N
    last = t >= t[-1] - 1.0
    row = {
        "crashed": False,
        "q_over_bound": float(np.max(np.abs(log["q"]) / np.asarray(c.q_bound))),
        "v_over_bound": float(np.max(np.abs(log["v"]) / np.asarray(c.v_bound))),
        "u_over_bound": float(np.max(np.abs(log["u"]) / np.asarray(c.u_bound))),
        "force_last_second_N": float(np.mean(force[last])),
        "force_error_pct": float(100.0 * abs(np.mean(force[last]) - fd) / fd),
        "fallbacks": int(result.summary["fallbacks"]),
        "recovery_s": None,
        "twin_recovery_s": None,
        "recovery_vs_twin_s": None,
        "twin_band_N": None,
    }
    if run.fault != "none":
        end = run.fault_start_s + run.fault_duration_s
        # The moving mean of the contact force over RECOVERY_WINDOW_S (noise moves the
        # admittance sample by sample): back within FORCE_TOL of F_d, and staying there.
        mean = moving_mean(force, c.period)
        row["recovery_s"] = recovery_time(t, mean, fd, FORCE_TOL * fd, end)
        if row["recovery_s"] <= RECOVERY_S:
            return row  # recovered within 5 % of F_d: no twin needed
        t2, force2, _, _ = _simulate(replace(run, fault="none"), duration_s)
        mean2 = moving_mean(force2, c.period)
        row["twin_recovery_s"] = recovery_time(t2, mean2, fd, FORCE_TOL * fd, end)
        band = row["twin_band_N"] = twin_band(t2, mean2, fd, end)
        row["recovery_vs_twin_s"] = recovery_time(t, mean, fd, band + FORCE_TOL * fd, end)
    return row


def recovered(row: dict) -> bool:
    """Back within 5 % of F_d RECOVERY_S after the fault; or, when even the fault-free twin
    misses that, back within the twin's band (twin_band) plus 5 % of F_d."""
    if row["recovery_s"] is None or row["recovery_s"] <= RECOVERY_S:
        return True
    twin_misses = row["twin_recovery_s"] is not None and row["twin_recovery_s"] > RECOVERY_S
    return (twin_misses and row["recovery_vs_twin_s"] is not None
            and row["recovery_vs_twin_s"] <= RECOVERY_S)


def _passes(row: dict) -> bool:
    if row["crashed"]:
        return False
    bounded = max(row["q_over_bound"], row["v_over_bound"], row["u_over_bound"]) <= BOUND_MARGIN
    return bounded and row["force_error_pct"] <= 100 * FORCE_TOL and recovered(row)


def run_campaign(n: int, out: Path, seed: int = 0, duration_s: float = 3.0,
                 workers: int = 2, only: list[int] | None = None) -> list[dict]:
    """Run the campaign (``only``: just those runs of the n drawn, e.g. one to reproduce);
    DIR/campaign.csv gains a row as each run finishes."""
    runs = draw_runs(n, seed, duration_s)
    if only is not None:
        runs = [runs[i] for i in sorted(set(only))]
    out.mkdir(parents=True, exist_ok=True)
    path = out / "campaign.csv"
    columns = list(asdict(runs[0])) + ["crashed", "error", "q_over_bound", "v_over_bound",
                                       "u_over_bound", "force_last_second_N",
                                       "force_error_pct", "fallbacks", "recovery_s",
                                       "twin_recovery_s", "recovery_vs_twin_s",
                                       "twin_band_N", "passed"]
    rows = []
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, columns)
        writer.writeheader()
        pending = list(runs)
        while pending:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(evaluate_run, r, duration_s): r for r in pending}
                try:
                    for fut in as_completed(futures):
                        run = futures[fut]
                        try:
                            row = fut.result()
                        except BrokenProcessPool:
                            raise
                        except Exception as e:  # a Python error fails this row only
                            row = {"crashed": True, "error": f"{type(e).__name__}: {e}"}
                        row = {**asdict(run), **row, "passed": None}
                        row["passed"] = _passes(row)
                        writer.writerow({k: row.get(k) for k in columns})
                        fh.flush()
                        rows.append(row)
                        pending.remove(run)
                except BrokenProcessPool:  # a native crash: its row fails, the rest go on
                    done = {r["index"] for r in rows}
                    crashed = next(r for f, r in futures.items()
                                   if r.index not in done and f.done() and f.exception())
                    row = {**asdict(crashed), "crashed": True, "error": "worker died",
                           "passed": False}
                    writer.writerow({k: row.get(k) for k in columns})
                    fh.flush()
                    rows.append(row)
                    pending.remove(crashed)
    return rows


def _seconds(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def _newtons(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def print_table(rows: list[dict], file=None) -> None:
    """The campaign's results: one line a run, then the totals (recovery per fault kind)."""
    file = sys.stdout if file is None else file
    print(f"{'run':>4} {'k_e N/m':>9} {'d':>2} {'noise':>5} {'F_d':>5} {'m':>3} "
          f"{'fault':>14} {'q/qb':>5} {'v/vb':>5} {'u/ub':>5} {'F err%':>7} {'recov s':>7} "
          f"{'twin s':>7} {'vs twin':>7} {'band N':>6} {'fb':>4} pass", file=file)
    for r in sorted(rows, key=lambda r: r["index"]):
        if r["crashed"]:
            print(f"{r['index']:4d} crashed: {r.get('error')}", file=file)
            continue
        print(f"{r['index']:4d} {r['stiffness_N_per_m']:9.3g} {r['delay_steps']:2d} "
              f"{r['noise_std_N']:5.2f} {r['desired_force_N']:5.2f} "
              f"{r['admittance_mass_kg']:3.0f} {r['fault']:>14} {r['q_over_bound']:5.2f} "
              f"{r['v_over_bound']:5.2f} {r['u_over_bound']:5.2f} {r['force_error_pct']:7.3f} "
              f"{_seconds(r['recovery_s']):>7} {_seconds(r.get('twin_recovery_s')):>7} "
              f"{_seconds(r.get('recovery_vs_twin_s')):>7} {_newtons(r.get('twin_band_N')):>6} "
              f"{r['fallbacks']:4d} "
              f"{'yes' if r['passed'] else 'NO'}", file=file)
    crashed = sum(r["crashed"] for r in rows)
    ok = [r for r in rows if not r["crashed"]]
    bounds = sum(1 for r in ok if max(
        r["q_over_bound"], r["v_over_bound"], r["u_over_bound"]) > BOUND_MARGIN)
    free = [r for r in ok if r["fault"] == "none"]
    print(f"{len(rows)} runs: {crashed} crashed, {bounds} bound violations, "
          f"{sum(bool(r['passed']) for r in rows)} passed; fault-free runs within "
          f"{100 * FORCE_TOL:g} % over the last second: "
          f"{sum(r['force_error_pct'] <= 100 * FORCE_TOL for r in free)} of {len(free)}",
          file=file)
    for kind in FAULT_KINDS:
        runs = [r for r in ok if r["fault"] == kind]
        if not runs:
            continue
        direct = sum(r["recovery_s"] <= RECOVERY_S for r in runs)
        twin = sum(recovered(r) for r in runs) - direct
        worst = max(r["recovery_s"] for r in runs)
        print(f"{kind:>14}: {direct + twin} of {len(runs)} recovered within {RECOVERY_S:g} s "
              f"({direct} within {100 * FORCE_TOL:g} % of F_d, {twin} within the "
              f"fault-free twin's deviation + {100 * FORCE_TOL:g} % of F_d, the twin's own "
              f"moving mean leaving the {100 * FORCE_TOL:g} % band); slowest to F_d "
              f"{worst:.3f} s",
              file=file)


def _cmd_campaign(args) -> int:
    if not (1 <= args.runs <= 100000):
        raise ConfigError(f"--runs: must be in [1, 100000], got {args.runs}")
    if not (math.isfinite(args.duration) and MIN_DURATION_S <= args.duration <= 60.0):
        raise ConfigError(f"--duration: must be in [{MIN_DURATION_S:g}, 60] s (a fault, its "
                          f"recovery and the last second), got {args.duration}")
    if not (1 <= args.workers <= 64):
        raise ConfigError(f"--workers: must be in [1, 64], got {args.workers}")
    try:
        only = parse_run_indexes(args.only, args.runs)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {out} exists and is not a folder")
    rows = run_campaign(args.runs, out, args.seed, args.duration, args.workers, only)
    print_table(rows)
    print(f"wrote {out / 'campaign.csv'}", file=sys.stderr)
    return 0 if all(r["passed"] for r in rows) else 1


def add_campaign_parser(sub) -> None:
    p = sub.add_parser("campaign", help="randomized robustness campaign of circle_force")
    p.add_argument("--runs", type=int, default=200, help="number of runs (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws")
    p.add_argument("--duration", type=float, default=3.0, help="simulated time per run [s]")
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    add_only_argument(p, "run only these runs of the --runs drawn")
    p.add_argument("--out", required=True, help="output folder (campaign.csv)")
    p.set_defaults(func=_cmd_campaign)
