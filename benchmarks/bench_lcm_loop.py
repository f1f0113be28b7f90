"""The two-process LCM loop (``hardware-sim`` + ``control --lcm``) on loopback: timing,
transport faults, a killed controller, and the agreement with the in-process run.

    python benchmarks/bench_lcm_loop.py                      # everything (about 15 min)
    python benchmarks/bench_lcm_loop.py --only timing --duration 10
    python benchmarks/bench_lcm_loop.py --only faults --fault-duration 3
    python benchmarks/bench_lcm_loop.py --only kill
    python benchmarks/bench_lcm_loop.py --only agreement --duration 10
    python benchmarks/bench_lcm_loop.py --rt-priority 20      # both processes SCHED_FIFO
    python benchmarks/bench_lcm_loop.py --only variants --rt-priority 20 --period 0.001 \
        --scenario circle_force --duration 10 --rounds 2

timing: circle_force and lwr7_table_binormal at the 3 ms period and at 1 ms (the FRI's
fastest): cycles, deadline misses, status-to-command latency median / p99 / max, RTI's
preparation after the command and the cycles it kept busy past a period, the round trip at
the station, the statuses lost, the commands missing, the force error.
faults: each transport fault alone on both arms (--fault-duration s): the worst |q'|, |u| and
|q| ratios to their bounds at the station, watchdog engagements, commands missing, periods the
velocity guard limited, the guard's worst one-period prediction error against the station's
simulation, NMPC fallbacks.
kill: SIGKILL the controller 1 s into a 3 s run: the station's watchdog, the speed when the
commands stopped (7 periods before the last engagement) and at the end.
variants: the real-time options (--cpu, --lock-memory, --no-gc-in-loop, --wait spin) side by
side on one scenario and period, interleaved over rounds: deadline misses, the latency's
histogram, the round trip, how late the station's statuses went out, and the cycles with page
faults, preemptions or garbage collection; then the slowest cycles of each run with their
phases (control.CYCLE_PHASES) and causes (realtime.CycleProbe).
agreement: the 3 ms clean-link runs against the in-process run with one period of
transport delay (mpfc_drake.deploy.agreement).
"""

from __future__ import annotations

import argparse
import os
import tempfile

import numpy as np

from mpfc_drake.config import load_any_scenario
from mpfc_drake.deploy.agreement import _errors, compare, simulate_with_transport_delay
from mpfc_drake.deploy.arm import deploy_arm
from mpfc_drake.deploy.control import CYCLE_PHASES, cycle_causes
from mpfc_drake.deploy.loop import run_loop
from mpfc_drake.deploy.realtime import CycleProbe

SCENARIOS = ("circle_force", "lwr7_table_binormal")
#: Options for both processes (--rt-priority, --start-timeout), set in main().
BOTH: list[str] = []
FAULTS = {
    "none": [],
    "drop 5 %": ["--drop-rate", "0.05"],
    "latency 2 ms": ["--latency-ms", "2"],
    "jitter 0-3 ms": ["--jitter-ms", "3"],
    "burst 1 %/period x 10": ["--burst-rate", "0.01", "--burst-length", "10"],
}


def _fmt(x, scale=1.0, digits=2) -> str:
    return "-" if x is None else f"{x * scale:.{digits}f}"


def _sci(x) -> str:
    return "-" if x is None else f"{x:.1e}"


def _force_error(arm, run) -> float | None:
    """Mean |F - F_d| [N] over the run's second half, the station's true force along
    d(theta) of the controller's plan one period earlier (agreement._errors)."""
    st, ct = run.station_log, run.control_log
    if not st or not ct or len(ct["t"]) < 4:
        return None
    period = arm.period
    k_st = np.round(st["t"] / period).astype(int)
    k_ct = np.round(ct["t"] / period).astype(int)
    common = k_ct[np.isin(k_ct + 1, k_st)]
    s = {k: v[np.searchsorted(k_st, common + 1)] for k, v in st.items()}
    c = {k: v[np.searchsorted(k_ct, common)] for k, v in ct.items()}
    _, force = _errors(arm, s, c)
    half = common >= common[-1] // 2
    return float(np.mean(np.abs(force[half] - abs(arm.scenario.admittance.desired_force))))


def guard_prediction_error(arm, log) -> float | None:
    """The velocity guard's worst one-period prediction error over a station log, as a share
    of each joint's bound: |predict(t_k, q_k, q'_k, u_k) - q'_k+1| / v_bound, u_k the torque
    the station applied."""
    if not log or len(log["t"]) < 2:
        return None
    t, q, v, u = log["t"], log["q"], log["v"], log["u"]
    return float(max(np.max(np.abs(arm.guard.predict(t[k], q[k], v[k], u[k]) - v[k + 1])
                            / arm.v_bound) for k in range(len(t) - 1)))


def timing(args, out) -> dict:
    print("\n### Timing (clean link)\n")
    print("| scenario | period [ms] | cycles | deadline misses | latency median / p99 / max "
          "[ms] | preparation after the command, median [ms] | cycles busy over a period | "
          "round trip median / p99 [ms] | statuses lost | commands missing | "
          "station real-time rate | force error [N] | status |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    runs = {}
    for name in SCENARIOS:
        for period in (0.003, 0.001):
            sets = [] if period == 0.003 else [f"controller.period={period}"]
            run = run_loop(name, args.duration, os.path.join(out, f"{name}_{period}"),
                           sets=sets, station_args=BOTH, control_args=BOTH, timeout_s=3600)
            runs[(name, period)] = run
            arm = deploy_arm(load_any_scenario(name, sets))
            c, s = run.control, run.station
            print(f"| {name} | {period * 1e3:g} | {c.get('cycles')} | "
                  f"{c.get('deadline_misses')} | {_fmt(c.get('latency_median_s'), 1e3)} / "
                  f"{_fmt(c.get('latency_p99_s'), 1e3)} / {_fmt(c.get('latency_max_s'), 1e3)} "
                  f"| {_fmt(c.get('preparation_median_s'), 1e3, 3)} | {c.get('overruns')} "
                  f"| {_fmt(s.get('round_trip_median_s'), 1e3)} / "
                  f"{_fmt(s.get('round_trip_p99_s'), 1e3)} | {c.get('lost_status')} | "
                  f"{s.get('missing_commands')} | {_fmt(s.get('real_time_rate'))} | "
                  f"{_fmt(_force_error(arm, run), 1.0, 3)} | {c.get('status')} |", flush=True)
    return runs


#: The real-time variants of --only variants, (the station's options, the controller's):
#: each spelled out whole, so that a variant does not depend on the options' defaults.
BASE = ["--cpu", "any", "--no-lock-memory", "--gc-in-loop", "--wait", "block"]
LOCK_NO_GC = ["--lock-memory", "--no-gc-in-loop"]
VARIANTS = {
    "base": (BASE, BASE),
    "cpu": (BASE + ["--cpu", "1"], BASE + ["--cpu", "0"]),
    "cpu-swapped": (BASE + ["--cpu", "0"], BASE + ["--cpu", "1"]),
    "cpu-control": (BASE, BASE + ["--cpu", "0"]),
    "lock": (BASE + ["--lock-memory"],) * 2,
    "no-gc": (BASE + ["--no-gc-in-loop"],) * 2,
    "spin": (BASE + ["--wait", "spin"],) * 2,
    "cpu+lock+no-gc": (BASE + ["--cpu", "1"] + LOCK_NO_GC, BASE + ["--cpu", "0"] + LOCK_NO_GC),
    "all": (BASE + ["--cpu", "1", "--wait", "spin"] + LOCK_NO_GC,
            BASE + ["--cpu", "0", "--wait", "spin"] + LOCK_NO_GC),
    "defaults": ([], []),
    "spin-control": ([], ["--wait", "spin"]),
    "prepare-in-cycle": ([], ["--prepare-in-cycle"]),
}
#: The latency histogram's bin edges, in periods.
BINS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, np.inf)
#: A cycle's phases in the controller's log, in their order within the cycle: the NMPC's
#: ``compute`` between the predictor and the publish (control.CYCLE_PHASES).
_PREDICT = CYCLE_PHASES.index("phase_predict") + 1
CAUSES = (*CYCLE_PHASES[:_PREDICT], "compute", *CYCLE_PHASES[_PREDICT:])
#: How slowest() names a realtime.CycleProbe field (others: the field's name in words).
PROBE_LABELS = {"major_faults": "major", "gc_s": "gc"}


def _probe_value(log: dict, name: str, i: int) -> str:
    """A CycleProbe field of cycle ``i``: a count or CPU, or a time [ms] (``_s``)."""
    value = log[name][i]
    return f"{value * 1e3:.3f}" if name.endswith("_s") else str(int(value))


def histogram(latency: np.ndarray, period: float) -> str:
    """Cycles per latency bin (BINS, in periods) as "a / b / ..."."""
    counts, _ = np.histogram(latency / period, bins=np.array(BINS))
    return " / ".join(str(c) for c in counts)


def slowest(log: dict, count: int = 5) -> list[str]:
    """The ``count`` longest cycles: latency, each phase, faults, preemptions, CPU, gc [ms]."""
    if not log or not len(log["latency"]):
        return []
    lines = []
    for i in np.argsort(log["latency"])[::-1][:count]:
        phases = ", ".join(f"{name.removeprefix('phase_')} {log[name][i] * 1e3:.3f}"
                           for name in CAUSES)
        extra = ", ".join(f"{PROBE_LABELS.get(name, name.replace('_', ' '))} "
                          f"{_probe_value(log, name, i)}" for name in CycleProbe.FIELDS)
        lines.append(f"cycle {i} (t = {log['t'][i]:.3f} s): latency "
                     f"{log['latency'][i] * 1e3:.3f} ms = {phases}; {extra}")
    return lines


def variants(args, out) -> None:
    """The real-time variants side by side, interleaved over ``args.rounds`` rounds."""
    period = args.period
    print(f"\n### Real-time variants: {args.scenario} at {period * 1e3:g} ms, "
          f"{args.duration:g} s, {args.rounds} round(s)\n")
    edges = " / ".join(f"{a:g}-{b:g}" for a, b in zip(BINS[:-1], BINS[1:], strict=True))
    print(f"| round | variant | load | cycles | deadline misses | latency median / p99 / max "
          f"[ms] | latency histogram, periods {edges} | compute median / max [ms] | round "
          "trip median / p99 [ms] | commands missing | status sent late p99 / max [ms] | "
          "control cycles with page faults / preempted / gc | station periods with page "
          "faults / preempted |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    sets = [] if period == 0.003 else [f"controller.period={period}"]
    details = []
    for r in range(args.rounds):
        for name in args.variants:
            station, control = VARIANTS[name]
            load = os.getloadavg()[0]
            run = run_loop(args.scenario, args.duration,
                           os.path.join(out, f"variant_{name}_{r}"), sets=sets,
                           station_args=station + BOTH, control_args=control + BOTH,
                           timeout_s=3600)
            c, s, log, slog = run.control, run.station, run.control_log, run.station_log
            lat = log.get("latency", np.zeros(0))
            scause = cycle_causes(slog) if slog else {}
            sfault = (scause.get("cycles_with_page_faults", "-"),
                      scause.get("cycles_preempted", "-"))
            print(f"| {r} | {name} | {load:.2f} | {c.get('cycles')} | "
                  f"{c.get('deadline_misses')} | {_fmt(c.get('latency_median_s'), 1e3)} / "
                  f"{_fmt(c.get('latency_p99_s'), 1e3)} / {_fmt(c.get('latency_max_s'), 1e3)} "
                  f"| {histogram(lat, period)} | {_fmt(c.get('compute_median_s'), 1e3)} / "
                  f"{_fmt(c.get('compute_max_s'), 1e3)} | "
                  f"{_fmt(s.get('round_trip_median_s'), 1e3)} / "
                  f"{_fmt(s.get('round_trip_p99_s'), 1e3)} | {s.get('missing_commands')} | "
                  f"{_fmt(s.get('send_late_p99_s'), 1e3)} / "
                  f"{_fmt(s.get('send_late_max_s'), 1e3)} | "
                  f"{c.get('cycles_with_page_faults')} / {c.get('cycles_preempted')} / "
                  f"{c.get('cycles_with_gc')} | {sfault[0]} / {sfault[1]} |", flush=True)
            details.append((r, name, slowest(log)))
    print("\nThe slowest cycles of each run (phases [ms]):\n")
    for r, name, lines in details:
        print(f"- round {r}, {name}:")
        for line in lines:
            print(f"  - {line}")


def faults(args, out) -> None:
    print(f"\n### Transport faults ({args.fault_duration:g} s, 3 ms)\n")
    print("| scenario | fault | max q' / bound | max u / bound | max q / bound | watchdog "
          "engagements | commands missing | velocity guard periods | guard prediction error "
          "/ bound | NMPC fallbacks | deadline misses |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        arm = deploy_arm(load_any_scenario(name, []))
        for label, options in FAULTS.items():
            run = run_loop(name, args.fault_duration,
                           os.path.join(out, f"fault_{name}_{label.split()[0]}"),
                           station_args=options + BOTH, control_args=BOTH, timeout_s=3600)
            s, c = run.station, run.control
            print(f"| {name} | {label} | {_fmt(s.get('max_abs_v_over_bound'), 1, 3)} | "
                  f"{_fmt(s.get('max_abs_u_over_bound'), 1, 3)} | "
                  f"{_fmt(s.get('max_abs_q_over_bound'), 1, 3)} | "
                  f"{s.get('watchdog_engagements')} | {s.get('missing_commands')} | "
                  f"{s.get('velocity_guard_periods')} | "
                  f"{_sci(guard_prediction_error(arm, run.station_log))} | "
                  f"{c.get('fallbacks')} | "
                  f"{c.get('deadline_misses')} |", flush=True)


def kill(args, out) -> None:
    print("\n### SIGKILL of the controller 1 s into a 3 s run\n")
    print("| scenario | watchdog engagements | braked at the end | speed at the kill [rad/s] "
          "| speed at the end [rad/s] | max q' / bound | max u / bound |")
    print("|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        run = run_loop(name, 3.0, os.path.join(out, f"kill_{name}"), station_args=BOTH,
                       control_args=BOTH, kill_controller_after_s=1.0, timeout_s=3600)
        s, log = run.station, run.station_log
        # the kill's engagement: the start of the last braked stretch (a loaded controller
        # may stall the watchdog earlier too), its commands stopped 7 periods before
        w = log["watchdog"] > 0.5 if log else np.zeros(0, bool)
        starts = np.flatnonzero(w & ~np.concatenate([[False], w[:-1]]))
        at_kill = float(np.max(np.abs(log["v"][max(0, starts[-1] - 7)]))) \
            if len(starts) else None
        print(f"| {name} | {s.get('watchdog_engagements')} | {s.get('braked_at_end')} | "
              f"{_fmt(at_kill, 1, 4)} | {s.get('final_speed_rad_per_s'):.2e} | "
              f"{_fmt(s.get('max_abs_v_over_bound'), 1, 3)} | "
              f"{_fmt(s.get('max_abs_u_over_bound'), 1, 3)} |", flush=True)


def agreement(args, out, runs) -> None:
    print(f"\n### Agreement with the in-process run, one period of delay ({args.duration:g} s,"
          " 3 ms)\n")
    print("| scenario | periods | max tool position difference [m] | max contact force "
          "difference [N] | mean path error LCM / in-process [m] | mean force error LCM / "
          "in-process [N] | commands missing |")
    print("|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        run = runs.get((name, 0.003)) or run_loop(
            name, args.duration, os.path.join(out, f"{name}_0.003"), station_args=BOTH,
            control_args=BOTH, timeout_s=3600)
        arm = deploy_arm(load_any_scenario(name, []))
        ref = simulate_with_transport_delay(arm.scenario, args.duration)
        r = compare(arm, run.station_log, run.control_log, ref)
        print(f"| {name} | {r['periods_compared']} | "
              f"{r['max_tool_position_difference_m']:.2e} | "
              f"{r['max_contact_force_difference_N']:.2e} | "
              f"{r['lcm_mean_path_error_m']:.2e} / {r['in_process_mean_path_error_m']:.2e} | "
              f"{r['lcm_mean_force_error_N']:.2e} / {r['in_process_mean_force_error_N']:.2e} "
              f"| {run.station.get('missing_commands')} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=("timing", "faults", "kill", "agreement", "variants"))
    ap.add_argument("--scenario", default="circle_force", help="variants: the scenario")
    ap.add_argument("--period", type=float, default=0.001, help="variants: the period [s]")
    ap.add_argument("--variants", nargs="+", choices=tuple(VARIANTS),
                    default=["base", "cpu", "cpu-control", "defaults"],
                    help="variants: which, in this order each round")
    ap.add_argument("--rounds", type=int, default=1, help="variants: rounds")
    ap.add_argument("--duration", type=float, default=10.0, help="timing and agreement [s]")
    ap.add_argument("--fault-duration", type=float, default=3.0, help="each fault run [s]")
    ap.add_argument("--out", default=None, help="keep the runs' folders here")
    ap.add_argument("--rt-priority", type=int, default=0,
                    help="run both processes under SCHED_FIFO at this priority")
    args = ap.parse_args()
    BOTH[:] = ["--start-timeout", "600", "--rt-priority", str(args.rt_priority)]
    out = args.out or tempfile.mkdtemp(prefix="bench_lcm_")
    print(f"load average {os.getloadavg()[0]:.2f}; rt priority {args.rt_priority}; runs in "
          f"{out}")
    runs = {}
    if args.only in (None, "timing"):
        runs = timing(args, out)
    if args.only in (None, "faults"):
        faults(args, out)
    if args.only in (None, "kill"):
        kill(args, out)
    if args.only in (None, "agreement"):
        agreement(args, out, runs)
    if args.only == "variants":
        variants(args, out)
    print(f"\nload average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
