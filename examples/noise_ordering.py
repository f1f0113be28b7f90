"""Why the nominal admittance rejects force noise better than the zero-stiffness one here
(the thesis's Figs. 5.11-5.12 show the opposite): the measured applied-force std
over the last second beside the std the linear loop predicts, for the scenarios'
Table 5.2 tunings and for a zero-stiffness damping b above the crossover.

The loop: the tool follows p~(theta, gamma) closely (w_1 = 5e10), so the applied force is
f = k_e gamma and the admittance (4.38), discretized exactly (zero-order hold, as in the OCP),
is driven by the measured force f + n, n white with std sigma per sample:
x_{k+1} = A x_k + b (F_d - k_e gamma_k - n_k) / m. The stationary covariance P of the
discrete Lyapunov equation gives std(f) = k_e sqrt(P_00); roughly k_e sigma sqrt(T / (2 b
(k_d + k_e))): more damping b and a stiffness k_d both shrink it, and Table 5.2 gives the
nominal admittance both (b 440 vs 6.5 sqrt(k_e m) = 291 N s/m, k_d 300 vs 0 N/m).

    python examples/noise_ordering.py --seeds 0 1 --duration 4
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.linalg import expm, solve_discrete_lyapunov

from mpfc_drake.admittance import make_admittance
from mpfc_drake.config import load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate


def predicted_force_std(scenario) -> float:
    """std of k_e gamma [N] in the linear loop above (exact ZOH admittance, period T)."""
    a = make_admittance(scenario)
    k_e, T, sigma = (scenario.environment.stiffness, scenario.controller.period,
                     scenario.force_sensor.noise_std)
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, :] = [-a.stiffness_N_per_m / a.mass_kg, -a.damping_N_s_per_m / a.mass_kg, 1.0]
    E = expm(M * T)
    Ad, bd = E[:2, :2], E[:2, 2]
    A = Ad - np.outer(bd, [k_e / a.mass_kg, 0.0])  # the measured force k_e gamma fed back
    b = bd / a.mass_kg
    P = solve_discrete_lyapunov(A, sigma**2 * np.outer(b, b))
    return k_e * math.sqrt(P[0, 0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--duration", type=float, default=4.0)
    args = ap.parse_args()
    cases = [("noise_nominal", []), ("noise_zero_stiffness", []),
             ("noise_zero_stiffness", ["admittance.damping=600"])]
    print("| scenario | b [N s/m] | k_d [N/m] | predicted std [N] | measured std (seeds) [N] |")
    print("|---|---|---|---|---|")
    for name, extra in cases:
        stds = []
        for seed in args.seeds:
            s = load_scenario(name, [f"force_sensor.seed={seed}", *extra])
            result = simulate(s, duration=args.duration)
            t = result.log["t"]
            f = exerted_force(result.log, result.parts.direction)
            stds.append(float(np.std(f[t >= t[-1] - 1.0])))
        a = make_admittance(s)
        print(f"| {name} {' '.join(extra)} | {a.damping_N_s_per_m:.0f} | "
              f"{a.stiffness_N_per_m:.0f} | {predicted_force_std(s):.3f} | "
              f"{', '.join(f'{x:.3f}' for x in stds)} |", flush=True)


if __name__ == "__main__":
    main()
