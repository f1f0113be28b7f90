"""Time one compiled evaluation of the n-joint arm model over the horizon.

For N RK4 intervals of period delta (default N = 10, delta = 3 ms, Table C.2): x_{k+1},
dx_{k+1}/dx_k, dx_{k+1}/du_k, y(q_{k+1}) and dy/dq, all in one call of the C code that
ocp/codegen.py compiles from arm/dynamics.py (the first run compiles, later runs load the
cached library). Prints the median and p99 of the call over random states near the
documented posture, for the seven-joint LWR IV and, through the same mechanism, the planar
two-joint arm, with each derivative route (CasADi's AD of the RNEA; the analytical recursion
of arm/rnea_derivatives.py) and each build (codegen's -O2; ocp/horizon.py's -O3
-march=native; the same with the interval inlined into one SX body, ``--builds sx``).

    python benchmarks/bench_lwr7_model.py --calls 2000
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from mpfc_drake.arm.discretization import rk4_interval
from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.ocp.horizon import NATIVE_FLAGS, horizon_function
from mpfc_drake.robot import RobotModel

#: build -> (compiler flags, the interval inlined into one SX body)
BUILDS = {"O2": (None, False), "native": (NATIVE_FLAGS, False), "sx": (NATIVE_FLAGS, True)}


def _time(kernel, X, U, calls: int) -> np.ndarray:
    kernel(X, U)  # warm-up
    out = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        kernel(X, U)
        out[i] = time.perf_counter() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=10, help="RK4 intervals N")
    ap.add_argument("--period", type=float, default=0.003, help="delta [s]")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--builds", nargs="+", default=["O2", "native"], choices=list(BUILDS),
                    help="O2: ocp/codegen.py's flags; native: ocp/horizon.py's; sx: native "
                         "with the interval inlined (about a minute to compile, once)")
    ap.add_argument("--methods", nargs="+", default=["ad", "analytic"],
                    choices=["ad", "analytic"],
                    help="derivative routes (ArmDynamics.acceleration_derivatives)")
    args = ap.parse_args()
    arms = {"lwr7 (7 joints)": (Lwr7Model(), POSTURE_RAD),
            "planar (2 joints)": (RobotModel(with_gravity=False), np.array([0.5, 1.2]))}
    print(f"N = {args.steps} RK4 intervals, delta = {args.period * 1e3:g} ms, "
          f"{args.calls} calls")
    print(f"{'arm':<20}{'derivatives':>12}{'build':>8}{'ops/interval':>14}{'compile [s]':>13}"
          f"{'median [us]':>13}{'p99 [us]':>10}")
    for (name, (robot, q_ref)), method, build in itertools.product(
            arms.items(), args.methods, args.builds):
        n = robot.nq
        dyn = ArmDynamics(robot.model, robot.tool_frame)
        ops = rk4_interval(dyn, args.period, method=method).expand().n_instructions()
        t0 = time.perf_counter()
        kernel = horizon_function(dyn, args.steps, args.period, method=method,
                                  flags=BUILDS[build][0], expand=BUILDS[build][1])
        compile_s = time.perf_counter() - t0
        if not kernel.compiled:
            print(f"{name}: not compiled (no C compiler?), skipped")
            continue
        rng = np.random.default_rng(0)  # the same states for every row of an arm
        X = np.vstack([q_ref[:, None] + rng.uniform(-0.2, 0.2, (n, args.steps)),
                       rng.uniform(-0.5, 0.5, (n, args.steps))])
        U = rng.uniform(-5.0, 5.0, (n, args.steps))
        t = _time(kernel, X, U, args.calls) * 1e6
        print(f"{name:<20}{method:>12}{build:>8}{ops:>14}{compile_s:>13.1f}"
              f"{np.median(t):>13.1f}{np.percentile(t, 99):>10.1f}")


if __name__ == "__main__":
    main()
