"""The RTI's hand-written C loops built with -O2 against ocp/codegen.py's VECTOR_FLAGS, in one
process, on the same prepared QP (prints figures, asserts nothing).

Per scenario: a short closed loop (``--warmup`` s) sets the RTI up, then the step that runs the
scenario's loops is called on its last plan, alternately with each build, ``--calls`` times
each: the dense route's shift-and-prepare (solvers/preparation.py: the kernel, the node
residuals, the condensing, DAQP's factorization) or, on the Riccati path (beyond
DAQP_MAX_HORIZON), the sparse route's feedback (solvers/riccati.py's passes). Printed: the
smallest and the median thread CPU time of a call [us] per build (the smallest is the figure
least inflated by other jobs on a shared machine) and whether the builds' outputs are equal
to the last bit.

    python benchmarks/bench_vectorized_builds.py
    python benchmarks/bench_vectorized_builds.py --set controller.horizon_steps=80 circle_pf
"""

from __future__ import annotations

import argparse
import ctypes
import time

import numpy as np

from mpfc_drake.ocp.codegen import DEFAULT_FLAGS, VECTOR_FLAGS, load_c_library
from mpfc_drake.solvers import riccati
from mpfc_drake.solvers.preparation import preparation_source

BUILDS = {"-O2": DEFAULT_FLAGS, "vector": VECTOR_FLAGS}


def _solver(name: str, overrides: list[str], warmup_s: float):
    """The RtiSolver of the scenario's controller after a closed loop of ``warmup_s``."""
    if name.startswith("lwr7_"):
        from mpfc_drake.assembly import make_diagram
        from mpfc_drake.config import load_any_scenario
        from mpfc_drake.simulate import simulate

        scenario = load_any_scenario(name, ["controller.solver=rti", *overrides])
        parts = make_diagram(scenario)
        simulate(scenario, warmup_s, parts=parts)
    else:
        import mpfc_drake.config.checks as checks
        from mpfc_drake.config import load_scenario
        from mpfc_drake.diagram import make_diagram
        from mpfc_drake.simulate import simulate

        checks.MAX_HORIZON_STEPS = max(checks.MAX_HORIZON_STEPS, 100)
        scenario = load_scenario(name, ["controller.solver=rti", *overrides])
        parts = make_diagram(scenario)
        simulate(scenario, duration=warmup_s, parts=parts)
    return parts.controller.solver


def _dense(rti):
    """(use(build), call, outputs) of the dense route's shift-and-prepare."""
    fast = rti._fast_preparation()
    libs = {b: load_c_library("mpfc_rti_prepare", preparation_source(), f)
            for b, f in BUILDS.items()}
    prep = rti._prep
    X, W, p = prep["X"].copy(), prep["W"].copy(), prep["p"].copy()
    buffers = rti.condenser.buffers
    work, n = rti.qp.c_workspace.work, rti.n
    m_general = rti.qp.m - n

    def use(build):
        fast._shift_fn, fast._prepare_fn = libs[build].mpfc_rti_shift, libs[build].mpfc_rti_prepare

    def call():
        fast.shift(X, W, p)
        fast.prepare()

    def outputs():
        call()
        return [buffers[k].copy() for k in ("M", "JM", "H", "b0", "bE", "bP", "r0")] + [
            np.ctypeslib.as_array(work.M, (m_general * n,)).copy()]

    return use, call, outputs


def _sparse(rti):
    """(use(build), call, outputs) of the sparse route's feedback (the Riccati passes)."""
    rq = rti.riccati
    libs = {b: load_c_library("mpfc_riccati", riccati._SOURCE, f) for b, f in BUILDS.items()}
    prep = rti._prep
    x0, p = prep["X"][0] + 1e-6, prep["p"].copy()  # a measurement off the plan
    act = rq.act.copy()

    def use(build):
        rq._pass = libs[build].mpfc_riccati_pass
        rq._pass.restype = ctypes.c_int

    def call():
        rq.act[...] = act
        rti._feedback_sparse(x0, p)

    def outputs():
        call()
        return [rq.dx.copy(), rq.du.copy(), rq.lam.copy()]

    return use, call, outputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*",
                    default=["circle_pf", "lwr7_helix", "lwr7_table_binormal"])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--calls", type=int, default=400, help="calls per build")
    ap.add_argument("--warmup", type=float, default=0.3, help="closed loop before [s]")
    args = ap.parse_args()
    print(f"{'scenario':22s} {'route':7s} " + " ".join(
        f"{b + ' min':>11s} {b + ' med':>11s}" for b in BUILDS) + "  min ratio  same bits")
    for name in args.scenarios:
        rti = _solver(name, args.set, args.warmup)
        route = "sparse" if rti.sparse else "dense"
        use, call, outputs = (_sparse if rti.sparse else _dense)(rti)
        got = {}
        for build in BUILDS:
            use(build)
            got[build] = outputs()
        same = all(np.array_equal(a, b) for a, b in zip(*got.values(), strict=True))
        times = {b: [] for b in BUILDS}
        for _ in range(args.calls):  # alternating: the machine's load falls on both
            for build in BUILDS:
                use(build)
                start = time.thread_time_ns()
                call()
                times[build].append((time.thread_time_ns() - start) / 1e3)
        use("vector")
        low = {b: float(np.min(t)) for b, t in times.items()}
        print(f"{name:22s} {route:7s} " + " ".join(
            f"{low[b]:9.1f}us {np.median(times[b]):9.1f}us" for b in BUILDS)
            + f"  {low['-O2'] / low['vector']:9.2f}  {same}", flush=True)


if __name__ == "__main__":
    main()
