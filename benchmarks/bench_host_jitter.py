"""How steady this host runs a fixed computation at a period: whether it can keep a control
loop's deadline at all, apart from any controller.

    python benchmarks/bench_host_jitter.py                          # 1 ms, 150 / 250 / 400 us
    python benchmarks/bench_host_jitter.py --period 0.003 --work-us 1000 --periods 3333
    python benchmarks/bench_host_jitter.py --rt-priority 0 --cpu any

Each run first calibrates a unit of work (a 40 x 40 linear solve, one BLAS thread) and then,
every period, waits for the period's start (clock_nanosleep, as the LCM loops wait) and runs
``work-us`` worth of units, timing each repetition's wall time and the thread's CPU time.
The same work every period: any spread is the host's (frequency, caches, other tenants, the
hypervisor), not the program's. Printed per work size: the wall time's median, p99, p99.9 and
max, the repetitions over 2x and 3x the median and over one period, and of the slow ones
(over 2x) how many lost wall time beyond their CPU time (CPU time under 0.8 of the wall: the
virtual CPU taken away; steal time is left out of a thread's CPU time where the kernel
accounts it). A controller whose cycle is c us on this host misses its deadline about as often
as the repetitions of c us of work ran over one period.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402  (after the BLAS thread count)

UNIT_SIZE = 40


def _unit_maker():
    rng = np.random.default_rng(0)
    a = rng.random((UNIT_SIZE, UNIT_SIZE)) + UNIT_SIZE * np.eye(UNIT_SIZE)
    b = rng.random(UNIT_SIZE)
    return lambda: np.linalg.solve(a, b)


def calibrate(unit, seconds: float = 0.5) -> float:
    """Seconds one unit of work takes, from a tight loop of ``seconds``."""
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        unit()
        count += 1
    return (time.perf_counter() - start) / count


def run(unit, units: int, period: float, periods: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall and thread CPU time [s] of ``units`` units, once every ``period`` s."""
    wall, cpu = np.zeros(periods), np.zeros(periods)
    due = time.perf_counter() + period
    for i in range(periods):
        while (left := due - time.perf_counter()) > 0.0:
            time.sleep(left)
        due += period
        w0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(units):
            unit()
        wall[i], cpu[i] = time.perf_counter() - w0, time.thread_time() - c0
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--period", type=float, default=0.001, help="the period [s]")
    ap.add_argument("--work-us", type=float, nargs="+", default=[150.0, 250.0, 400.0],
                    help="the work each period [us], one run each")
    ap.add_argument("--periods", type=int, default=10000, help="periods a run")
    ap.add_argument("--rt-priority", type=int, default=20,
                    help="SCHED_FIFO priority (0: the normal scheduler)")
    ap.add_argument("--cpu", default="0", help="the CPU to run on, or 'any'")
    args = ap.parse_args()
    if args.cpu != "any":
        os.sched_setaffinity(0, {int(args.cpu)})
    if args.rt_priority > 0:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
    unit = _unit_maker()
    per_unit = calibrate(unit)
    print(f"load average {os.getloadavg()[0]:.2f}; period {args.period * 1e3:g} ms, "
          f"{args.periods} periods a run; rt priority {args.rt_priority}, cpu {args.cpu}; "
          f"one unit {per_unit * 1e6:.2f} us\n")
    print("| work [us] | wall median / p99 / p99.9 / max [us] | over 2x / 3x the median | "
          "over one period | slow ones with CPU time < 0.8 wall |")
    print("|---|---|---|---|---|")
    for work in args.work_us:
        units = max(1, round(work * 1e-6 / per_unit))
        wall, cpu = run(unit, units, args.period, args.periods)
        med = float(np.median(wall))
        slow = wall > 2.0 * med
        p99, p999 = np.percentile(wall, [99, 99.9])
        print(f"| {work:g} | {med * 1e6:.0f} / {p99 * 1e6:.0f} / {p999 * 1e6:.0f} / "
              f"{wall.max() * 1e6:.0f} | {int(slow.sum())} / {int(np.sum(wall > 3.0 * med))} | "
              f"{int(np.sum(wall > args.period))} | "
              f"{int(np.sum(slow & (cpu < 0.8 * wall)))} |", flush=True)
    print(f"\nload average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
