"""The delay_phase_margin rule against the sampled force loop's linearization.

    python benchmarks/bench_force_loop_margin.py [--margin 45] [--mass 1] [--period 0.003]

For force_sensor.delay_steps 0..10 and environment stiffness 1e3..1e7 N/m, prints the
rule's damping b (make_admittance: the damping ratio's or the continuous delay-aware one,
the larger), the rule's continuous phase margin with the delay (d + 1) periods, the sampled
loop's phase margin and spectral radius with that b (mpfc_drake.force_loop_margin, Drake's
Linearize), the b the sampled loop needs for the margin, and the sampled margin of the rule
with the delay (d + 1/2) periods.
"""

from __future__ import annotations

import argparse
import time

from mpfc_drake.force_loop_margin import rule_table


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--margin", type=float, default=45.0, help="phase margin asked [deg]")
    p.add_argument("--mass", type=float, default=1.0, help="admittance mass [kg]")
    p.add_argument("--period", type=float, default=0.003, help="controller period [s]")
    args = p.parse_args()
    start = time.perf_counter()
    rows = rule_table(mass_kg=args.mass, period_s=args.period,
                      phase_margin_deg=args.margin)
    print("| d | k_e [N/m] | rule b [N s/m] | rule PM [deg] | sampled PM [deg] | rho | "
          "sampled b [N s/m] | (d+1/2) rule PM [deg] |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['delay_steps']} | {r['stiffness_N_per_m']:.0e} | {r['rule_damping']:.4g} "
              f"| {r['rule_margin_deg']:.2f} | {r['sampled_margin_deg']:.2f} | "
              f"{r['spectral_radius']:.4f} | {r['sampled_damping']:.4g} | "
              f"{r['half_period_margin_deg']:.2f} |")
    low = [r for r in rows if r["sampled_margin_deg"] < args.margin - 0.01]
    print(f"\n{len(rows)} cells; sampled margin below {args.margin:g} deg in {len(low)}; "
          f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
