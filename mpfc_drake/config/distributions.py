"""The checks of a scenario's ``randomization:`` section (mpfc_drake.randomization): each key a
numeric scenario key (or ``robot.initial_q_offset``), each value one of Drake's schema
distributions of the key's size with finite parameters."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

import numpy as np
from pydrake.common.schema import (
    Deterministic,
    DeterministicVectorX,
    Gaussian,
    GaussianVectorX,
    Uniform,
    UniformDiscrete,
    UniformVectorX,
)

from mpfc_drake.config.limits import ConfigError
from mpfc_drake.config.schema import Distribution

#: Realized by the station's plant in SetRandomState (an offset [rad] added to q0).
JOINT_OFFSET_KEY = "robot.initial_q_offset"
_VECTORS = (DeterministicVectorX, GaussianVectorX, UniformVectorX)
_NAMES = "!Uniform, !Gaussian, !UniformDiscrete, !Deterministic, a number, !UniformVector, " \
         "!GaussianVector, !DeterministicVector"


def is_vector(distribution: Any) -> bool:
    return isinstance(distribution, _VECTORS)


def _size(distribution: Any) -> int:
    """The number of entries a distribution draws (1 for a scalar one)."""
    return len(distribution.Mean()) if is_vector(distribution) else 1


def lookup_key(scenario: Any, key: str) -> tuple[Any, str, Any]:
    """(section, field name, its type) of a dotted scenario key; ConfigError if unknown."""
    obj, parts = scenario, key.split(".")
    for i, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(
            obj) else {}
        if part not in fields:
            where = ".".join(parts[:i]) or "the scenario's root"
            raise ConfigError(f"randomization.{key}: unknown scenario key ({part!r} is not "
                              f"a key of {where}; allowed: {', '.join(fields) or 'none'})")
        if i == len(parts) - 1:
            hints = typing.get_type_hints(type(obj))
            return obj, part, hints[part]
        obj = getattr(obj, part)
    raise AssertionError("unreachable")


def numeric_kind(hint: Any) -> str | None:
    """'float', 'int', 'list' (of floats) or None for a key that is not a number."""
    inner = hint
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        inner = next(a for a in typing.get_args(hint) if a is not type(None))
    if inner is float:
        return "float"
    if inner is int:
        return "int"
    if typing.get_origin(inner) is list and typing.get_args(inner) == (float,):
        return "list"
    return None


def check_randomization(scenario: Any, n_joints: int) -> None:
    """Refuse an unknown key, a key that is not a number, or a distribution of the wrong
    size or with bad parameters (ConfigError naming the key)."""
    for key, dist in scenario.randomization.items():
        where = f"randomization.{key}"
        if not isinstance(dist, (float, int, *typing.get_args(Distribution))):
            raise ConfigError(f"{where}: must be one of {_NAMES}")
        _check_parameters(where, dist)
        if key == JOINT_OFFSET_KEY:
            if is_vector(dist) and _size(dist) != n_joints:
                raise ConfigError(f"{where}: must draw {n_joints} entries (one a joint) or "
                                  f"one, got {_size(dist)}")
            continue
        obj, name, hint = lookup_key(scenario, key)
        kind = numeric_kind(hint)
        if kind is None:
            raise ConfigError(f"{where}: {key} is not a number; allowed: numeric keys and "
                              f"{JOINT_OFFSET_KEY}")
        if kind == "list":
            current = getattr(obj, name)
            if not is_vector(dist):
                raise ConfigError(f"{where}: {key} is a list: use a vector distribution "
                                  "(!UniformVector, !GaussianVector, !DeterministicVector)")
            if current and _size(dist) != len(current):
                raise ConfigError(f"{where}: must draw {len(current)} entries, got "
                                  f"{_size(dist)}")
        elif is_vector(dist):
            raise ConfigError(f"{where}: {key} is a number: use a scalar distribution "
                              "(!Uniform, !Gaussian, !UniformDiscrete, !Deterministic)")
        elif kind == "int" and not isinstance(dist, (UniformDiscrete, Deterministic, int,
                                                     float)):
            raise ConfigError(f"{where}: {key} is a whole number: use !UniformDiscrete "
                              "{values: [...]} or !Deterministic")


def _check_parameters(where: str, dist: Any) -> None:
    if isinstance(dist, Uniform | UniformVectorX):
        lo, hi = np.atleast_1d(dist.min), np.atleast_1d(dist.max)
        if lo.shape != hi.shape or not np.all(np.isfinite(lo) & np.isfinite(hi)) or np.any(
                lo > hi):
            raise ConfigError(f"{where}: min and max must be finite, of one size, min <= max")
    elif isinstance(dist, Gaussian | GaussianVectorX):
        mean, std = np.atleast_1d(dist.mean), np.atleast_1d(dist.stddev)
        if not (std.size in (1, mean.size) and np.all(np.isfinite(mean))
                and np.all(np.isfinite(std)) and np.all(std >= 0)):
            raise ConfigError(f"{where}: mean and stddev must be finite, stddev >= 0")
    elif isinstance(dist, UniformDiscrete):
        if not dist.values or not all(math.isfinite(v) for v in dist.values):
            raise ConfigError(f"{where}: values must be a non-empty list of finite numbers")


