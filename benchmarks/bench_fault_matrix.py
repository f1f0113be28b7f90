"""The fault matrix of the fallback's safety, on both arms: every force spike of 100, 300 and
1000 N, both signs, on each axis of the measured force (1.0 s to 1.25 s), a start 3 mm inside
a 5e4 N/m surface, and the four faults overlapping; per run the largest |q'| / bound and
|u| / bound, when the force is back within 5 % of F_d after the last fault (its 0.25 s moving
mean, as the campaign's ``recovery_s``), the NMPC's fallback samples and the status.

    python benchmarks/bench_fault_matrix.py                         # both arms, ~10 min
    python benchmarks/bench_fault_matrix.py --arms circle_force --magnitudes 1000
    python benchmarks/bench_fault_matrix.py --estimator-paths       # + the seven-joint
                                      # scenarios' whole paths with the velocity estimator on

Not a timed test: the ratios and times do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import itertools
import sys

import numpy as np

from mpfc_drake.campaign import (
    FORCE_TOL,
    force_and_bound_ratios,
    moving_mean,
    recovery_time,
)
from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.stack import stack_of

DURATION_S = 2.4
SPIKE = (1.0, 0.25)  # start, duration [s]
OVERLAPPING = ("[{kind: force_spike, start: 1.0, duration: 0.25, value: VALUE}, "
               "{kind: contact_loss, start: 1.05, duration: 0.15}, "
               "{kind: sensor_dropout, start: 0.95, duration: 0.2}, "
               "{kind: solver_failure, start: 1.1, duration: 0.1}]")
SEVEN_JOINT_PATHS = ("lwr7_table_binormal", "lwr7_helix", "lwr7_sphere_force")


def run_case(name: str, label: str, overrides: list[str], fault_end_s: float | None,
             duration_s: float = DURATION_S) -> dict:
    """One run's row (a refusal is a row too)."""
    try:
        scenario = load_scenario(name, [f"simulation.duration={duration_s}", *overrides])
        result = stack_of(scenario).simulate(scenario)
    except ConfigError as e:
        return {"scenario": name, "case": label, "refused": str(e)}
    force, ratios = force_and_bound_ratios(result, scenario)
    row = {"scenario": name, "case": label, "v": ratios["v_over_bound"],
           "u": ratios["u_over_bound"], "q": ratios["q_over_bound"],
           "fallbacks": result.summary.get("fallbacks"),
           "status": result.summary.get("status"), "recovery_s": None}
    if fault_end_s is not None and scenario.admittance.desired_force > 0:
        t, fd = result.log["t"], scenario.admittance.desired_force
        mean = moving_mean(force, scenario.controller.period)
        row["recovery_s"] = recovery_time(t, mean, fd, FORCE_TOL * fd, fault_end_s)
    return row


def spike_cases(name: str, magnitudes: list[float]) -> list[tuple[str, list[str], float]]:
    """(label, overrides, fault end [s]) of every spike of the arm's force size."""
    axes = 3 if load_scenario(name, []).arm == "lwr7" else 2
    cases = []
    for magnitude, sign, axis in itertools.product(magnitudes, (1.0, -1.0), range(axes)):
        value = [0.0] * axes
        value[axis] = sign * magnitude
        cases.append((f"spike {value}", [
            f"faults=[{{kind: force_spike, start: {SPIKE[0]}, duration: {SPIKE[1]}, "
            f"value: {value}}}]"], SPIKE[0] + SPIKE[1]))
    return cases


def wall_start_case(name: str) -> tuple[str, list[str], None]:
    """A start 3 mm inside a 5e4 N/m surface."""
    scenario = load_scenario(name, [])
    if scenario.arm == "lwr7":  # the start configuration with the tool 3 mm into the table
        from mpfc_drake.task import make_lwr7_task as make_task

        task = make_task(scenario)
        target = (task.robot.tool_position(task.q0)
                  - 0.003 * np.asarray(scenario.surface.normal, dtype=float))
        q = task.q0.copy()
        for _ in range(20):  # Gauss-Newton on the tool position, least-norm steps
            error = target - task.robot.tool_position(q)
            q += np.linalg.pinv(task.robot.tool_jacobian(q)) @ error
        shift = f"robot.initial_q={[float(x) for x in q]}"
    else:
        shift = "environment.surface_offset=-0.003"
    return "start 3 mm inside 5e4 N/m", [shift, "environment.stiffness=5e4"], None


def overlapping_case(name: str) -> tuple[str, list[str], float]:
    axes = 3 if load_scenario(name, []).arm == "lwr7" else 2
    value = [0.0] * axes
    value[-1] = 300.0
    return "four faults overlapping", [f"faults={OVERLAPPING.replace('VALUE', str(value))}"], 1.25


def _cell(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def print_row(row: dict) -> None:
    if "refused" in row:
        print(f"| {row['scenario']} | {row['case']} | refused: {row['refused'][:90]} "
              "| | | | | |", flush=True)
        return
    print(f"| {row['scenario']} | {row['case']} | {row['v']:.3f} | {row['u']:.3f} "
          f"| {row['q']:.3f} | {_cell(row['recovery_s'], '.3f')} | {row['fallbacks']} "
          f"| {row['status']} |", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--arms", nargs="+", default=["circle_force", "lwr7_table_binormal"])
    parser.add_argument("--magnitudes", nargs="+", type=float, default=[100.0, 300.0, 1000.0])
    parser.add_argument("--estimator-paths", action="store_true",
                        help="also the seven-joint scenarios' whole paths with "
                             "velocity_estimator.enabled=true")
    args = parser.parse_args(argv)
    print("| scenario | case | max q' / bound | max u / bound | max q / bound "
          "| force back within 5 % after [s] | fallbacks | status |")
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    for name in args.arms:
        for label, overrides, end in [*spike_cases(name, args.magnitudes),
                                      wall_start_case(name), overlapping_case(name)]:
            rows.append(run_case(name, label, overrides, end))
            print_row(rows[-1])
    if args.estimator_paths:
        for name in SEVEN_JOINT_PATHS:
            length = load_scenario(name, []).duration_s
            rows.append(run_case(name, "whole path, velocity estimator on",
                                 ["velocity_estimator.enabled=true"], None, length))
            print_row(rows[-1])
    ran = [r for r in rows if "refused" not in r]
    worst_v = max(r["v"] for r in ran)
    worst_u = max(r["u"] for r in ran)
    late = [r for r in ran if r["recovery_s"] is not None and r["recovery_s"] > 1.0]
    print(f"\n{len(rows)} runs, {len(rows) - len(ran)} refused: largest |q'| / bound "
          f"{worst_v:.4f}, |u| / bound {worst_u:.4f}; force back within 5 % later than 1 s "
          f"after the fault: {len(late)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
