"""Delay compensation methods side by side (Sec. 2.3.2): force_delay at each delay
without compensation, with ``force_shift`` and with ``forward_simulation``; prints the force
ripple (std of the applied force over the last second), the 5 % settling time and the force
error of the last second's mean.

    python examples/delay_compensation_methods.py --delays 5 10 --duration 4
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.linalg import expm

from mpfc_drake.admittance import make_admittance
from mpfc_drake.config import load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate

METHODS = {"none": ["controller.delay_compensation=false"],
           "force_shift": ["controller.delay_compensation=true",
                           "controller.delay_compensation_method=force_shift"],
           "forward_simulation": ["controller.delay_compensation=true",
                                  "controller.delay_compensation_method=forward_simulation"]}


def delayed_loop_radius(scenario, delay_steps: int) -> float:
    """Spectral radius of the admittance loop with the force fed back d samples late: the
    zero-order-hold admittance (4.38) driven by k_e gamma_{k-d} (the tool on p~, f = k_e gamma).
    >= 1: the delayed loop oscillates (the chattering of Fig. 5.10)."""
    a = make_admittance(scenario)
    k_e, T, m = scenario.environment.stiffness, scenario.controller.period, a.mass_kg
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, :] = [-a.stiffness_N_per_m / m, -a.damping_N_s_per_m / m, 1.0]
    E = expm(M * T)
    n = 2 + delay_steps
    A = np.zeros((n, n))
    A[:2, :2] = E[:2, :2]
    A[:2, n - 1 if delay_steps else 0] -= E[:2, 2] * k_e / m
    if delay_steps:
        A[2, 0] = 1.0  # shift register of gamma
        for i in range(3, n):
            A[i, i - 1] = 1.0
    return float(max(abs(np.linalg.eigvals(A))))


def first_unstable_delay(scenario, limit: int = 400) -> int | None:
    """The smallest delay [samples] at which the delayed loop is unstable (None: > limit)."""
    return next((d for d in range(limit) if delayed_loop_radius(scenario, d) >= 1.0), None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays", type=int, nargs="+", default=[5, 10])
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    base = load_scenario("force_delay", args.set)
    print(f"delayed admittance loop: first unstable delay {first_unstable_delay(base)} samples "
          f"(b = {make_admittance(base).damping_N_s_per_m:.1f} N s/m)")
    print("| delay | compensation | ripple std last 1 s [N] | settling 5 % [s] | force error [%] |")
    print("|---|---|---|---|---|")
    for delay in args.delays:
        for method, overrides in METHODS.items():
            s = load_scenario("force_delay", [f"force_sensor.delay_steps={delay}", *overrides,
                                              *args.set])
            result = simulate(s, duration=args.duration)
            t = result.log["t"]
            f = exerted_force(result.log, result.parts.direction)
            F_d = s.admittance.desired_force
            last = t >= t[-1] - 1.0
            out = np.abs(f - F_d) > 0.05 * F_d
            settling = float(t[out][-1] + s.controller.period) if out.any() else 0.0
            print(f"| {delay} | {method} | {np.std(f[last]):.2e} | {settling:.3f} | "
                  f"{100 * abs(np.mean(f[last]) - F_d) / F_d:.3f} |", flush=True)


if __name__ == "__main__":
    main()
