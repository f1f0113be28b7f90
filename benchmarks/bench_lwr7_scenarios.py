"""The three seven-joint scenarios against issue 17's criteria, one table (prints, asserts nothing).

Runs each scenario (its YAML: rti at the 3 ms period) for ``--duration`` seconds (default: the
whole path, 17.49 s) and prints, per scenario, the criteria of lwr7/metrics.py: the largest
path error after 0.2 s, the largest force error over the last second [%], the force's largest
angle to the surface normal [deg], the solver failures, the joints' worst limit ratios
(position, velocity, u + g(q)), the update's median and 99th percentile [ms], and the load
average before and after (the update times are wall times: on a shared machine they include
the time other processes held the cores). With ``--agreement K``: SNOPT against the
converged RTI on K states sampled from each run (lwr7/agreement.py, SNOPT warm-started at
RTI's plan): the largest |u_0| difference [N m] and relative cost difference.

    python benchmarks/bench_lwr7_scenarios.py --agreement 4
    python benchmarks/bench_lwr7_scenarios.py --duration 3 lwr7_helix
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from mpfc_drake.config import load_any_scenario, set_duration
from mpfc_drake.lwr7.agreement import compare_at
from mpfc_drake.lwr7.simulate import simulate_lwr7

SCENARIOS = ("lwr7_helix", "lwr7_sphere_force", "lwr7_table_binormal")


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    parser.add_argument("--agreement", type=int, default=0,
                        help="states sampled for SNOPT vs RTI (0: none)")
    args = parser.parse_args()
    header = (f"{'scenario':22s} {'path err':>9s} {'F err %':>9s} {'angle':>8s} {'fail':>4s} "
              f"{'q':>5s} {'v':>5s} {'tau':>5s} {'upd med':>7s} {'upd p99':>7s} "
              f"{'wall s':>7s}  load before/after")
    rows, agreement = [], []
    for name in args.scenarios:
        scenario = load_any_scenario(name)
        set_duration(scenario, args.duration)
        before = os.getloadavg()[0]
        result = simulate_lwr7(scenario)
        after = os.getloadavg()[0]
        s = result.summary
        rows.append(
            f"{name:22s} {_fmt(s['max_path_error_after_0.2s_m'], '9.2e')} "
            f"{_fmt(s['max_force_error_last_second_percent'], '9.2e')} "
            f"{_fmt(s['max_force_angle_in_contact_deg'], '8.1e')} {s['solver_failures']:4d} "
            f"{s['joint_position_ratio_max']:5.3f} {s['joint_velocity_ratio_max']:5.3f} "
            f"{s['joint_torque_ratio_max']:5.3f} {1e3 * s['update_time_median_s']:7.3f} "
            f"{1e3 * s['update_time_p99_s']:7.3f} {s['wall_time_s']:7.1f}  "
            f"{before:.2f} / {after:.2f}")
        print(rows[-1], flush=True)
        if args.agreement:
            log = result.log
            sampled = np.linspace(100, len(log["t"]) - 1, args.agreement).astype(int)
            for r in compare_at(scenario, log, sampled):
                agreement.append(
                    f"{name:22s} t {r['t_s']:7.3f} s  |du0| rti-snopt {r['du0_rti_snopt_N_m']:.1e}"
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


if __name__ == "__main__":
    main()
