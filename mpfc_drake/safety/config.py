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

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.config import ConfigError, load_typed, load_yaml
from mpfc_drake.safety import polytopes as pt
from mpfc_drake.safety.inevitable import LinearSafetyProblem

#: Largest accepted magnitude of any entry (state units / SI).
MAX_ABS = 1e6


class SafetyConfigError(ConfigError):
    """Invalid safety problem description (one line naming the key)."""


@dataclass
class ObstacleConfig:
    """The extended obstacle S = {x : A x <= b} (6.5)-(6.6)."""

    A: list[list[float]] = field(default_factory=list)
    """(k, n) face normals."""
    b: list[float] = field(default_factory=list)
    """(k,) offsets."""


@dataclass
class ProblemConfig:
    """PROBLEM.yaml: the linear system (6.1) with its boxes and obstacle (every key required)."""

    A: list[list[float]] = field(default_factory=list)
    B: list[list[float]] = field(default_factory=list)
    x_lower: list[float] = field(default_factory=list)
    x_upper: list[float] = field(default_factory=list)
    u_lower: list[float] = field(default_factory=list)
    u_upper: list[float] = field(default_factory=list)
    obstacle: ObstacleConfig = field(default_factory=ObstacleConfig)


KEYS = tuple(f.name for f in fields(ProblemConfig))


def _matrix(data: Any, key: str, ndim: int, where: str = "") -> np.ndarray:
    name = f"{where}{key}"
    try:
        arr = np.asarray(getattr(data, key), dtype=float)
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
    try:  # Drake's yaml_load_typed: unknown, missing and mistyped keys
        data = load_typed(ProblemConfig, data, required=True, root="problem")
    except ConfigError as exc:
        raise SafetyConfigError(str(exc)) from None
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
    obs = data.obstacle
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
        data = load_yaml(text, "problem file")
    except ConfigError as exc:
        raise SafetyConfigError(str(exc)) from None
    return problem_from_dict(data)
