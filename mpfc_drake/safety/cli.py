"""``mpfc-drake safety ...`` subcommands (wired into the main CLI by ``add_safety_parser``).

    mpfc-drake safety inevitable PROBLEM.yaml [--method exact|thesis] --out DIR
        -> DIR/inevitable.json {"method", "sets": [{"A", "b"}, ...], "hull": {"A", "b"},
           "iterations": k, "stop_reason": ...} (+ "safe_sets" for the exact method; for a
           "product" set "sets" and "hull" are null) and DIR/inevitable.png for 2-D problems.
    mpfc-drake safety mpc PROBLEM.yaml --x0 "[...]" --goal "[...]" --horizon H --steps N
                          [--method exact|thesis] [--no-inevitable] [--weights "[...]"] --out DIR
        -> DIR/mpc.npz with x (N+1, n), u (N, m), feasible (N,) booleans.
    mpfc-drake safety campaign PROBLEM.yaml --runs N [--method ...] [--no-inevitable]
                               [--skip K | --only K[,K...] ...] --out DIR
        -> DIR/campaign.csv (one row per closed loop) and a summary line.

``exact`` (default) avoids the exact inevitable set, i.e. keeps the state in the maximal
controlled-invariant subset of ``X \\ S``; ``thesis`` avoids the union of the sets of recursion
(6.9) and ``S``; ``--no-inevitable`` avoids ``S`` only.

Errors in the input print ``error: <message>`` to stderr, return 2 and write nothing. A closed
loop that touches the (closed) obstacle or leaves ``X`` is reported on stderr and returns 1.
All files are written atomically (temporary file in DIR, then rename).
"""

from __future__ import annotations

import argparse
import functools
import io
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.campaign import add_only_argument, parse_run_indexes
from mpfc_drake.config import ConfigError
from mpfc_drake.out_dir import write_atomically
from mpfc_drake.safety import plan
from mpfc_drake.safety.config import SafetyConfigError, load_problem
from mpfc_drake.safety.inevitable import (
    METHODS,
    ExactInevitableResult,
    SetTooComplexError,
    compute,
)
from mpfc_drake.safety.mpc import CollisionFreeMpc


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda f: f.write(data))


def _poly_json(p: HPolyhedron) -> dict[str, Any]:
    return {"A": p.A().tolist(), "b": p.b().tolist()}


def _vector(text: str, name: str, size: int) -> np.ndarray:
    """Parse a YAML/JSON list such as ``"[0.55, 0.2]"`` of length ``size``."""
    try:
        arr = np.asarray(yaml.safe_load(text), dtype=float)
    except (yaml.YAMLError, TypeError, ValueError) as exc:
        raise SafetyConfigError(
            f'{name}: must be a list of {size} numbers like "[0.5, 0.0]"'
        ) from exc
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise SafetyConfigError(
            f"{name}: must be a list of {size} finite numbers, got shape {arr.shape}"
        )
    return arr


def _exit_codes(handler: Callable[[argparse.Namespace], int]):
    """``handler`` reporting ``error: <message>`` on stderr: exit 2 for bad input (a
    ConfigError), 1 for a set too complex to compute (SetTooComplexError)."""

    @functools.wraps(handler)
    def run(args: argparse.Namespace) -> int:
        try:
            return handler(args)
        except (ConfigError, SetTooComplexError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2 if isinstance(exc, ConfigError) else 1

    return run


def cmd_inevitable(args: argparse.Namespace) -> int:
    """Handler of ``safety inevitable``."""
    from mpfc_drake.safety.plotting import comparison_png, figure_png

    problem = load_problem(args.problem)
    res = compute(problem, args.method, max_iter=args.max_iter)
    out = Path(args.out)
    # a product set (4-state robot, 104 safe pieces) has too many complement pieces to list
    # (one subtraction already gives 99): safe_sets only, "sets": null (X minus their union)
    listed = res.stop_reason != "product"
    doc = {
        "method": args.method,
        "sets": [_poly_json(p) for p in res.sets] if listed else None,
        "hull": _poly_json(res.hull) if listed and res.hull is not None else None,
        "iterations": res.iterations,
        "stop_reason": res.stop_reason,
    }
    if isinstance(res, ExactInevitableResult):
        doc["safe_sets"] = [_poly_json(p) for p in res.safe]
    png = None
    if problem.A.shape[0] == 2 and res.sets:
        if args.method == "exact":
            png = comparison_png(problem, res, compute(problem, "thesis", max_iter=args.max_iter))
        else:
            png = figure_png(
                [
                    ("inevitable set recursion", problem, res, "recursion"),
                    ("convex hull", problem, res, "hull"),
                ]
            )
    atomic_write(out / "inevitable.json", json.dumps(doc, indent=1).encode())
    if png is not None:
        atomic_write(out / "inevitable.png", png)
    count = f"{len(res.sets)} inevitable sets" if listed else f"{len(res.safe)} safe sets"
    print(
        f"{count} ({args.method}, {res.iterations} iterations, "
        f"{res.stop_reason}); wrote {out / 'inevitable.json'}"
    )
    return 0


def _exact_constraints(problem, exact: ExactInevitableResult):
    """``(avoid, keep_in, last_only)`` of the exact MPC.

    C keeps off S by the margin already: no separate big-M for S. A product set (4-state robot,
    ~100 pieces) is imposed on ``x(N)`` only and ``x(1..N-1)`` avoid S (see ``mpc.py``).
    """
    if exact.stop_reason == "product":
        return [problem.obstacle], exact.safe, True
    return [], exact.safe, False


def mpc_constraints(problem, method: str, no_inevitable: bool, max_iter: int = 200):
    """``(avoid, keep_in, last_only)``: S only, S and every X^k (thesis), or stay in C (exact)."""
    if no_inevitable:
        return [problem.obstacle], None, False
    res = compute(problem, method, max_iter=max_iter)
    if method == "exact":
        return _exact_constraints(problem, res)
    return [problem.obstacle, *res.sets], None, False


def constraints_for(problem, method: str, no_inevitable: bool, max_iter: int = 200):
    """``(avoid, keep_in, last_only, is_safe)``; ``is_safe`` (exact set's) picks the goals."""
    exact = compute(problem, "exact", max_iter=max_iter)
    if no_inevitable:
        return [problem.obstacle], None, False, exact.is_safe
    if method == "exact":
        return (*_exact_constraints(problem, exact), exact.is_safe)
    return (*mpc_constraints(problem, method, False, max_iter), exact.is_safe)


def _failure_line(collisions: int, outside: int) -> str | None:
    if not collisions and not outside:
        return None
    return f"error: unsafe run: {collisions} samples in the obstacle, {outside} samples outside X"


def cmd_mpc(args: argparse.Namespace) -> int:
    """Handler of ``safety mpc``."""
    problem = load_problem(args.problem)
    n = problem.A.shape[0]
    x0, goal = _vector(args.x0, "--x0", n), _vector(args.goal, "--goal", n)
    weights = None if args.weights is None else _vector(args.weights, "--weights", n)
    if args.horizon < 1 or args.steps < 1:
        raise SafetyConfigError("--horizon/--steps: must be positive integers")
    avoid, keep_in, last_only = mpc_constraints(
        problem, args.method, args.no_inevitable, args.max_iter
    )
    if keep_in is not None and not any(p.PointInSet(x0, 1e-9) for p in keep_in):
        print("note: --x0 lies in the inevitable set: no input avoids S and X's bounds for ever")
    mpc = CollisionFreeMpc(
        problem, avoid, args.horizon, weights, keep_in=keep_in, keep_in_last_only=last_only
    )
    res = plan.guided_simulate(problem, mpc, x0, goal, args.steps)
    buf = io.BytesIO()
    np.savez(buf, x=res.x, u=res.u, feasible=res.feasible)
    out = Path(args.out)
    atomic_write(out / "mpc.npz", buf.getvalue())
    collisions, outside = res.collisions(problem.obstacle), res.outside(
        problem.x_lower, problem.x_upper
    )
    print(
        f"{int(res.feasible.sum())}/{args.steps} steps feasible, "
        f"collision={collisions > 0}, outside X={outside > 0}; wrote {out / 'mpc.npz'}"
    )
    line = _failure_line(collisions, outside)
    if line:
        print(line, file=sys.stderr)
        return 1
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    """Handler of ``safety campaign``."""
    from mpfc_drake.safety.campaign import failures, run_campaign, summary, to_csv

    problem = load_problem(args.problem)
    if args.runs < 1 or args.steps < 1:
        raise SafetyConfigError("--runs/--steps: must be positive integers")
    if args.skip is not None and args.only is not None:
        raise SafetyConfigError("--skip: cannot be combined with --only (--only names the "
                                "runs to run; --skip K is --only K..N-1)")
    if args.skip is not None and not 0 <= args.skip < args.runs:
        raise SafetyConfigError(f"--skip: must be in 0..{args.runs - 1} (--runs {args.runs})")
    only = parse_run_indexes(args.only, args.runs)
    if not 1 <= args.min_horizon <= args.max_horizon:
        raise SafetyConfigError("--min-horizon/--max-horizon: need 1 <= min <= max")
    avoid, keep_in, last_only, is_safe = constraints_for(
        problem, args.method, args.no_inevitable, args.max_iter
    )
    out = Path(args.out)
    partial = out / "campaign.partial.csv"  # the runs so far; replaced by campaign.csv at the end
    rows = run_campaign(
        problem,
        keep_in,
        is_safe,
        args.runs,
        steps=args.steps,
        horizons=(args.min_horizon, args.max_horizon),
        seed=args.seed,
        avoid=avoid,
        keep_in_last_only=last_only,
        on_row=lambda done: atomic_write(partial, to_csv(done).encode()),
        skip=args.skip or 0,
        only=None if only is None else set(only),
    )
    atomic_write(out / "campaign.csv", to_csv(rows).encode())
    partial.unlink(missing_ok=True)
    print(f"{summary(rows)}; wrote {out / 'campaign.csv'}")
    bad = failures(rows)
    if bad:
        print(f"error: unsafe campaign: {bad} of {len(rows)} runs failed", file=sys.stderr)
        return 1
    return 0


def add_safety_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``safety {inevitable, mpc, campaign}`` on the main CLI's subparsers."""
    safety = subparsers.add_parser(
        "safety", help="inevitable collision sets, collision-free MPC (Ch. 6)",
        description="Inevitable collision sets and collision-free MPC (Ch. 6)."
    )
    sub = safety.add_subparsers(dest="safety_command", required=True)

    p_inev = _problem_parser(sub, "inevitable",
                             "compute the inevitable set (exact or thesis (6.9))")
    _set_options(p_inev, cmd_inevitable, no_inevitable=False)

    p_mpc = _problem_parser(sub, "mpc", "closed-loop big-M MPC (6.15) around the obstacle")
    p_mpc.add_argument("--x0", required=True, help='initial state, e.g. "[0.55, 0.2]"')
    p_mpc.add_argument("--goal", required=True, help='goal state, e.g. "[0.69, 0.0]"')
    p_mpc.add_argument("--horizon", type=int, required=True, help="prediction horizon N [steps]")
    p_mpc.add_argument("--steps", type=int, required=True, help="closed-loop steps")
    p_mpc.add_argument("--weights", default=None, help="1-norm state weights (default all 1)")
    _set_options(p_mpc, cmd_mpc)

    p_camp = _problem_parser(sub, "campaign", "random safe starts and goals, closed-loop checks")
    p_camp.add_argument("--runs", type=int, required=True, help="number of closed loops")
    p_camp.add_argument("--steps", type=int, default=100, help="closed-loop steps per run")
    p_camp.add_argument("--min-horizon", type=int, default=1, help="smallest horizon N")
    p_camp.add_argument("--max-horizon", type=int, default=10, help="largest horizon N")
    p_camp.add_argument("--seed", type=int, default=0, help="random seed")
    p_camp.add_argument("--skip", type=int, default=None, metavar="K",
                        help="leave out the first K runs of this --runs campaign (its draws "
                        "depend on --runs): finish or split a stopped campaign; not with "
                        "--only")
    add_only_argument(p_camp, "run only these runs of this --runs campaign (same draws); "
                      "not with --skip")
    _set_options(p_camp, cmd_campaign)


def _problem_parser(sub: argparse._SubParsersAction, name: str,
                    help_text: str) -> argparse.ArgumentParser:
    """The sub-command ``name`` on a PROBLEM.yaml."""
    parser = sub.add_parser(name, help=help_text)
    parser.add_argument("problem", help="PROBLEM.yaml")
    return parser


def _set_options(parser: argparse.ArgumentParser, handler, no_inevitable: bool = True) -> None:
    """The options every sub-command ends with (the set's method, its iteration cap, --out,
    with ``no_inevitable`` --no-inevitable) and ``handler`` with its exit codes."""
    if no_inevitable:
        parser.add_argument("--no-inevitable", action="store_true",
                            help="avoid only the obstacle")
    parser.add_argument("--max-iter", type=int, default=200,
                        help="iteration cap of the recursion")
    parser.add_argument("--out", required=True, help="output directory")
    parser.set_defaults(func=_exit_codes(handler))
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="exact",
        help="exact: complement of the maximal controlled-invariant set; thesis: recursion (6.9)",
    )
