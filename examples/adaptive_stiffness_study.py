"""Adaptive admittance against a stiffness that steps 1000 -> 10000 -> 3000 N/m (scenario
adaptive_stiffness_steps): the adaptive, fixed nominal (k^_e = 1000 N/m) and zero-stiffness
admittances, then the adaptive one with 20 % force noise (force_sensor.noise_std = 2 N).

    python examples/adaptive_stiffness_study.py [--noise-only] [--json out/adaptive_study.json]

Prints per schedule segment: the mean force and largest error over the half second before the
next step, the peak error after the step, the 2 % settling time and the stiffness estimate's
error 0.3 s after the step (mpfc_drake.adaptive_study).
"""

import argparse
import json
from pathlib import Path

from mpfc_drake.adaptive_study import format_table, run_kinds
from mpfc_drake.config import load_scenario

NOISE_STD_N = 2.0  # 20 % of F_d = 10 N


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise-only", action="store_true", help="only the noisy adaptive run")
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args()
    results = {}
    if not args.noise_only:
        results.update(run_kinds(load_scenario("adaptive_stiffness_steps")))
    noisy = load_scenario("adaptive_stiffness_steps", [f"force_sensor.noise_std={NOISE_STD_N}"])
    results["adaptive+noise"] = run_kinds(noisy, ("adaptive",))["adaptive"]
    print(format_table(results))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
