"""``mpfc-drake safety ...`` subcommands (wired into the main CLI by ``add_safety_parser``).

    mpfc-drake safety inevitable PROBLEM.yaml --out DIR
        -> DIR/inevitable.json {"sets": [{"A", "b"}, ...], "hull": {"A", "b"}, "iterations": k,
           "stop_reason": ...} and DIR/inevitable.png for 2-D problems.
    mpfc-drake safety mpc PROBLEM.yaml --x0 "[...]" --goal "[...]" --horizon H --steps N
                          [--no-inevitable] [--weights "[...]"] --out DIR
        -> DIR/mpc.npz with x (N+1, n), u (N, m), feasible (N,) booleans.

Errors in the input print ``error: <message>`` to stderr, return 2 and write nothing.
All files are written atomically (temporary file in DIR, then rename).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.safety.config import SafetyConfigError, load_problem
from mpfc_drake.safety.inevitable import inevitable_set
from mpfc_drake.safety.mpc import CollisionFreeMpc, simulate


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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


def cmd_inevitable(args: argparse.Namespace) -> int:
    """Handler of ``safety inevitable``."""
    from mpfc_drake.safety.plotting import figure_png

    try:
        problem = load_problem(args.problem)
    except SafetyConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res = inevitable_set(problem, max_iter=args.max_iter)
    out = Path(args.out)
    doc = {
        "sets": [_poly_json(p) for p in res.sets],
        "hull": _poly_json(res.hull) if res.hull is not None else None,
        "iterations": res.iterations,
        "stop_reason": res.stop_reason,
    }
    png = None
    if problem.A.shape[0] == 2 and res.sets:
        png = figure_png(
            [
                ("inevitable set recursion", problem, res, "recursion"),
                ("convex hull", problem, res, "hull"),
            ]
        )
    atomic_write(out / "inevitable.json", json.dumps(doc, indent=1).encode())
    if png is not None:
        atomic_write(out / "inevitable.png", png)
    print(f"{res.iterations} inevitable sets ({res.stop_reason}); wrote {out / 'inevitable.json'}")
    return 0


def cmd_mpc(args: argparse.Namespace) -> int:
    """Handler of ``safety mpc``."""
    try:
        problem = load_problem(args.problem)
        n = problem.A.shape[0]
        x0, goal = _vector(args.x0, "--x0", n), _vector(args.goal, "--goal", n)
        weights = None if args.weights is None else _vector(args.weights, "--weights", n)
        if args.horizon < 1 or args.steps < 1:
            raise SafetyConfigError("--horizon/--steps: must be positive integers")
    except SafetyConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    avoid = [problem.obstacle]
    if not args.no_inevitable:
        hull = inevitable_set(problem, max_iter=args.max_iter).hull
        if hull is not None:
            avoid.append(hull)
    res = simulate(CollisionFreeMpc(problem, avoid, args.horizon, weights), x0, goal, args.steps)
    buf = io.BytesIO()
    np.savez(buf, x=res.x, u=res.u, feasible=res.feasible)
    out = Path(args.out)
    atomic_write(out / "mpc.npz", buf.getvalue())
    print(
        f"{int(res.feasible.sum())}/{args.steps} steps feasible, "
        f"collision={res.collided(problem.obstacle)}; wrote {out / 'mpc.npz'}"
    )
    return 0


def add_safety_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``safety {inevitable, mpc}`` on the main CLI's subparsers."""
    safety = subparsers.add_parser(
        "safety", help="inevitable collision sets and collision-free MPC (Ch. 6)"
    )
    sub = safety.add_subparsers(dest="safety_command", required=True)

    p_inev = sub.add_parser("inevitable", help="compute X^1..X^k and their convex hull")
    p_inev.add_argument("problem", help="PROBLEM.yaml")
    p_inev.add_argument("--out", required=True, help="output directory")
    p_inev.add_argument("--max-iter", type=int, default=200, help="iteration cap of the recursion")
    p_inev.set_defaults(func=cmd_inevitable)

    p_mpc = sub.add_parser("mpc", help="closed-loop big-M MPC (6.15) around the obstacle")
    p_mpc.add_argument("problem", help="PROBLEM.yaml")
    p_mpc.add_argument("--x0", required=True, help='initial state, e.g. "[0.55, 0.2]"')
    p_mpc.add_argument("--goal", required=True, help='goal state, e.g. "[0.69, 0.0]"')
    p_mpc.add_argument("--horizon", type=int, required=True, help="prediction horizon N [steps]")
    p_mpc.add_argument("--steps", type=int, required=True, help="closed-loop steps")
    p_mpc.add_argument("--weights", default=None, help="1-norm state weights (default all 1)")
    p_mpc.add_argument("--no-inevitable", action="store_true", help="avoid only the obstacle")
    p_mpc.add_argument("--max-iter", type=int, default=200, help="iteration cap of the recursion")
    p_mpc.add_argument("--out", required=True, help="output directory")
    p_mpc.set_defaults(func=cmd_mpc)
