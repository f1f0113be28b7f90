"""The n-joint NMPC block's closed loop on the seven-joint station (issue 17).

lwr7/nmpc_loop.py's run_closed_loop: Lwr7Station with the NMPC block (RTI at the 3 ms period,
N = 10) from rest on the path's start, full-state measurement, on one of its tasks
(``--task``): issue17_helix in free space (default), the table line pressed with 10 N, the
ball's circle of latitude pressed with 5 N. Prints the path error ||y - p~(theta, gamma)||
after 0.2 s, in contact the force along d over the last 0.5 s and the largest angle of the
contact force to the surface normal there, the solver failures (fallbacks), the
smallest joint-position margin and the largest |q'| / v_bound and |u| / u_bound, and the
update time (the block's compute: median, p99, max over the updates after the first, cold
one) with the feedback phase's, and the load average; ``--weights`` also runs the loop
without the redundancy rows (ocp/cost.py) to show what they resolve.

    python benchmarks/bench_lwr7_nmpc.py --duration 1.0
    python benchmarks/bench_lwr7_nmpc.py --duration 2.0 --weights
    python benchmarks/bench_lwr7_nmpc.py --task table --duration 1.5
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from mpfc_drake.lwr7.nmpc_loop import (
    TASKS,
    FreeSpaceWeights,
    diagnostic,
    free_space_settings,
    run_closed_loop,
    task,
)
from mpfc_drake.lwr7.robot import Lwr7Model


def _report(label: str, log: dict, settings, surface) -> None:
    t = log["t"]
    after = t > 0.2
    update = diagnostic(log, "solve_time")[1:] * 1e6
    feedback = diagnostic(log, "feedback_time")[1:] * 1e6
    print(f"{label}")
    print(f"  path error after 0.2 s: max {np.max(log['path_error'][after]):.2e} m, "
          f"mean {np.mean(log['path_error'][after]):.2e} m; theta {log['theta'][0]:.4f} -> "
          f"{log['theta'][-1]:.4f}")
    if surface is not None:
        last = t > t[-1] - 0.5
        f = log["f_contact"][last]
        normal = np.array([surface.outward_normal(y) for y in log["y"][last]])
        cos = np.sum(f * normal, axis=1) / np.linalg.norm(f, axis=1)
        print(f"  force along d, last 0.5 s: mean {np.mean(log['f_exerted'][last]):.4f} N, "
              f"range {np.min(log['f_exerted'][last]):.4f} .. "
              f"{np.max(log['f_exerted'][last]):.4f} N; angle to the surface normal at most "
              f"{np.degrees(np.arccos(np.min(np.clip(cos, -1.0, 1.0)))):.2e} deg")
    print(f"  solver failures (fallbacks): {int(diagnostic(log, 'fallbacks')[-1])} of "
          f"{len(t)} updates")
    print(f"  joint limits: smallest position margin {np.min(log['margin']):.3f} rad, "
          f"max |q'|/v_bound {np.max(np.abs(log['v']) / settings.v_bound):.3f}, "
          f"max |u|/u_bound {np.max(np.abs(log['u']) / settings.u_bound):.4f}, "
          f"max |q - q0| {np.max(np.abs(log['q'] - log['q'][0])):.3f} rad")
    print(f"  update: median {np.median(update):.0f} us, p99 {np.percentile(update, 99):.0f} us,"
          f" max {np.max(update):.0f} us; feedback median {np.median(feedback):.0f} us, p99 "
          f"{np.percentile(feedback, 99):.0f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    parser.add_argument("--task", choices=tuple(TASKS), default="helix")
    parser.add_argument("--weights", action="store_true",
                        help="also run without the redundancy rows, and with q' only")
    args = parser.parse_args()
    robot = Lwr7Model()
    base = task(args.task, robot)
    runs = [("joint velocity 1, posture 1 (default)", FreeSpaceWeights())]
    if args.weights:
        runs += [("no redundancy rows", FreeSpaceWeights(joint_velocity=0.0, posture=0.0)),
                 ("joint velocity 1 only", FreeSpaceWeights(posture=0.0))]
    print(f"lwr7 {args.task}, rti, 3 ms, N = 10, {args.duration} s; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for label, weights in runs:
        redundancy = free_space_settings(robot, base["path"], weights=weights)
        settings = replace(base["settings"],
                           weights_joint_velocity=redundancy.weights_joint_velocity,
                           weights_posture=redundancy.weights_posture,
                           posture=redundancy.posture)
        start = time.perf_counter()
        log = run_closed_loop(args.duration, **(base | {"settings": settings}))
        _report(f"{label}: wall {time.perf_counter() - start:.1f} s", log, settings,
                base.get("surface"))
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
