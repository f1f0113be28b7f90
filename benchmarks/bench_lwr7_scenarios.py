"""The seven-joint scenarios against their criteria, one table (prints, asserts nothing).

Runs each scenario (its YAML: rti at the 3 ms period) for ``--duration`` seconds (default: the
whole path, 17.49 s), with the ``--set KEY=VALUE`` overrides of ``mpfc-drake simulate``, and
prints, per run, the criteria of metrics.py: the largest path error after 0.2 s, the
largest force error over the last second [%], the force's largest angle to the surface normal
[deg], the solver failures, the joints' worst limit ratios (position, velocity, u + g(q)), the
joints' largest excursion from the start max |q - q0| [rad] (the self-motion), the update's
median and 99th percentile [ms], and the load average before and after (the update times are
wall times: on a shared machine they include the time other processes held the cores).
With ``--redundancy``: each scenario also without the posture rows and without any redundancy
rows (controller.weights_posture, weights_joint_velocity set to zeros: ocp/cost.py's rows
dropped), to show what they resolve. With ``--agreement K``: SNOPT against the converged RTI
on K states sampled from each run (lwr7/agreement.py, SNOPT warm-started at RTI's plan): the
largest |u_0| difference [N m] and relative cost difference.

    python benchmarks/bench_lwr7_scenarios.py --agreement 4
    python benchmarks/bench_lwr7_scenarios.py --duration 3 lwr7_helix
    python benchmarks/bench_lwr7_scenarios.py --duration 1 --redundancy lwr7_helix
    python benchmarks/bench_lwr7_scenarios.py --duration 2 lwr7_table_binormal lwr7_sphere_force
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from mpfc_drake.config import ConfigError, load_any_scenario, set_duration
from mpfc_drake.lwr7.agreement import compare_at
from mpfc_drake.simulate import simulate

SCENARIOS = ("lwr7_helix", "lwr7_sphere_force", "lwr7_table_binormal")
_ZEROS = "[0, 0, 0, 0, 0, 0, 0]"
#: --redundancy's variants: label -> overrides.
REDUNDANCY = {"": [], "no posture rows": [f"controller.weights_posture={_ZEROS}"],
              "no redundancy rows": [f"controller.weights_posture={_ZEROS}",
                                     f"controller.weights_joint_velocity={_ZEROS}"]}


def _fmt(value, spec: str) -> str:
    """``value`` formatted by ``spec`` ("9.2e"), or a "-" as wide for None."""
    return f"{'-':>{int(spec.split('.')[0])}s}" if value is None else format(value, spec)


def _runs(args) -> list[tuple[str, object]]:
    """(label, checked scenario) of every run, all loaded before the first one starts."""
    variants = REDUNDANCY if args.redundancy else {"": []}
    runs = []
    for name in args.scenarios:
        for label, extra in variants.items():
            scenario = load_any_scenario(name, [*args.set, *extra])
            set_duration(scenario, args.duration)
            runs.append((f"{name} {label}".strip(), scenario))
    return runs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="scenario override, as mpfc-drake simulate --set (repeatable)")
    parser.add_argument("--redundancy", action="store_true",
                        help="also run without the posture rows and without any redundancy rows")
    parser.add_argument("--agreement", type=int, default=0,
                        help="states sampled for SNOPT vs RTI (0: none)")
    args = parser.parse_args()
    try:
        runs = _runs(args)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    width = max(22, *(len(label) for label, _ in runs))
    header = (f"{'scenario':{width}s} {'path err':>9s} {'F err %':>9s} {'angle':>8s} "
              f"{'fail':>4s} {'q':>5s} {'v':>5s} {'tau':>5s} {'|q-q0|':>6s} {'upd med':>7s} "
              f"{'upd p99':>7s} {'wall s':>7s}  load before/after")
    print(header, flush=True)
    rows, agreement = [], []
    for label, scenario in runs:
        before = os.getloadavg()[0]
        result = simulate(scenario)
        after = os.getloadavg()[0]
        s, log = result.summary, result.log
        rows.append(
            f"{label:{width}s} {_fmt(s['max_path_error_after_0.2s_m'], '9.2e')} "
            f"{_fmt(s['max_force_error_last_second_percent'], '9.2e')} "
            f"{_fmt(s['max_force_angle_in_contact_deg'], '8.1e')} {s['solver_failures']:4d} "
            f"{s['joint_position_ratio_max']:5.3f} {s['joint_velocity_ratio_max']:5.3f} "
            f"{s['joint_torque_ratio_max']:5.3f} "
            f"{np.max(np.abs(log['q'] - log['q'][0])):6.3f} "
            f"{1e3 * s['update_time_median_s']:7.3f} {1e3 * s['update_time_p99_s']:7.3f} "
            f"{s['wall_time_s']:7.1f}  {before:.2f} / {after:.2f}")
        print(rows[-1], flush=True)
        if args.agreement:
            sampled = np.linspace(100, len(log["t"]) - 1, args.agreement).astype(int)
            for r in compare_at(scenario, log, sampled):
                agreement.append(
                    f"{label:{width}s} t {r['t_s']:7.3f} s  |du0| rti-snopt "
                    f"{r['du0_rti_snopt_N_m']:.1e}"
                    f"  closed loop-snopt {r['du0_closed_loop_snopt_N_m']:.1e} N m"
                    f"  (|u0| {r['max_abs_u0_N_m']:.2f})"
                    f"  cost rel {r['cost_relative_difference']:+.1e}"
                    f"  snopt: {r['snopt_status']}")
                print(agreement[-1], flush=True)
    print()
    print(header)
    print("\n".join(rows))
    if agreement:
        print()
        print("\n".join(agreement))
    return 0


if __name__ == "__main__":
    sys.exit(main())
