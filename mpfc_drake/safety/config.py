"""PROBLEM.yaml loading and validation for the safety tools.

Keys (all required, nothing else allowed)::

    A: [[...]]            # (n, n) state matrix of (6.1)
    B: [[...]]            # (n, m) input matrix of (6.1)
    x_lower: [...]        # (n,) state box X (SI units of the states, e.g. m, m/s)
    x_upper: [...]
    u_lower: [...]        # (m,) input box U (must contain 0)
    u_upper: [...]
    obstacle: {A: [[...]], b: [...]}   # extended obstacle S = {x : A x <= b}, used as S ∩ X

The obstacle may constrain some coordinates only (e.g. a band on the position): it is intersected
with ``X`` and must meet it. Every number must be finite and at most ``MAX_ABS`` in magnitude
(SI units); larger entries (e.g. ``1e154``) overflow the set algebra and are refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.safety import polytopes as pt
from mpfc_drake.safety.inevitable import LinearSafetyProblem

KEYS = ("A", "B", "x_lower", "x_upper", "u_lower", "u_upper", "obstacle")
#: Largest accepted magnitude of any entry (state units / SI).
MAX_ABS = 1e6


class SafetyConfigError(ValueError):
    """Invalid safety problem description (one line naming the key)."""


def _matrix(data: dict[str, Any], key: str, ndim: int, where: str = "") -> np.ndarray:
    name = f"{where}{key}"
    try:
        arr = np.asarray(data[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise SafetyConfigError(
            f"{name}: must be a numeric {'matrix' if ndim == 2 else 'list'}"
        ) from exc
    if arr.ndim != ndim or arr.size == 0 or not np.all(np.isfinite(arr)):
        kind = "non-empty list of lists (matrix)" if ndim == 2 else "non-empty list of numbers"
        raise SafetyConfigError(f"{name}: must be a finite {kind}, got shape {arr.shape}")
    if np.max(np.abs(arr)) > MAX_ABS:
        raise SafetyConfigError(
            f"{name}: entries must lie within ±{MAX_ABS:g}, got {np.max(np.abs(arr)):g}"
        )
    return arr


def _shape(name: str, arr: np.ndarray, shape: tuple[int, ...]) -> None:
    if arr.shape != shape:
        raise SafetyConfigError(f"{name}: expected shape {shape}, got {arr.shape}")


def problem_from_dict(data: Any) -> LinearSafetyProblem:
    """Validate ``data`` (parsed YAML) and build a :class:`LinearSafetyProblem`."""
    if not isinstance(data, dict):
        raise SafetyConfigError(f"problem: must be a mapping with keys {', '.join(KEYS)}")
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise SafetyConfigError(f"{unknown[0]}: unknown key; allowed keys are {', '.join(KEYS)}")
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise SafetyConfigError(f"{missing[0]}: missing key; required keys are {', '.join(KEYS)}")
    a, b = _matrix(data, "A", 2), _matrix(data, "B", 2)
    n, m = a.shape[0], b.shape[1]
    _shape("A", a, (n, n))
    _shape("B", b, (n, m))
    vec = {k: _matrix(data, k, 1) for k in ("x_lower", "x_upper", "u_lower", "u_upper")}
    for k in ("x_lower", "x_upper"):
        _shape(k, vec[k], (n,))
    for k in ("u_lower", "u_upper"):
        _shape(k, vec[k], (m,))
    if np.any(vec["x_lower"] >= vec["x_upper"]):
        raise SafetyConfigError("x_lower: must be strictly below x_upper in every entry")
    if np.any(vec["u_lower"] > 0) or np.any(vec["u_upper"] < 0):
        raise SafetyConfigError(
            "u_lower/u_upper: the input box must contain 0 (u_lower <= 0 <= u_upper)"
        )
    obs = data["obstacle"]
    if not isinstance(obs, dict) or set(obs) != {"A", "b"}:
        raise SafetyConfigError("obstacle: must be a mapping with exactly the keys A and b")
    h_mat, h = _matrix(obs, "A", 2, "obstacle."), _matrix(obs, "b", 1, "obstacle.")
    _shape("obstacle.A", h_mat, (h.size, n))
    if np.any(np.linalg.norm(h_mat, axis=1) < 1e-9):
        raise SafetyConfigError("obstacle.A: every row must have a non-zero normal")
    poly = HPolyhedron(h_mat, h)
    if poly.IsEmpty():
        raise SafetyConfigError("obstacle: the polytope {x : A x <= b} is empty")
    inside = pt.reduce(pt.normalized(poly).Intersection(pt.box(vec["x_lower"], vec["x_upper"])))
    if inside.IsEmpty():
        raise SafetyConfigError("obstacle: the polytope {x : A x <= b} does not meet X")
    return LinearSafetyProblem(
        a, b, vec["x_lower"], vec["x_upper"], vec["u_lower"], vec["u_upper"], inside
    )


def load_problem(path: str | Path) -> LinearSafetyProblem:
    """Read and validate PROBLEM.yaml."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise SafetyConfigError(f"problem file: cannot read {path}: {exc.strerror}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SafetyConfigError(f"problem file: {path} is not valid YAML") from exc
    return problem_from_dict(data)
