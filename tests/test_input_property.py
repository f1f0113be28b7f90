"""Property-based: random values for every scenario key never hang or crash the command line.

For every key of the schema (walked from the dataclasses of mpfc_drake.config) hypothesis
draws values of the key's type (NaN, inf, huge, tiny, negative) and values of other types
(strings, lists, null). ``mpfc-drake simulate`` (in-process ``main``) with a very short
``--duration`` must return 0 or 2 (2: one ``error:`` line), never raise, never write
invalid JSON, and finish within WALL_CAP_S.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import shutil
import signal
import tempfile
import time
import types
import typing
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mpfc_drake.cli import main  # noqa: E402
from mpfc_drake.config import Scenario  # noqa: E402

DURATION_S = 0.01
"""Simulated time of each drawn run [s] (three controller periods at 3 ms)."""
WALL_CAP_S = 30.0
"""Wall-clock cap of one drawn run [s]: building the diagram takes about 1 s, the three
samples milliseconds; a run allowed to take longer (an endless integration, a huge horizon)
is a validation gap."""
BASES = ("impedance_circle", "circle_force")
#: The string values the schema's choice keys accept (so drawn strings also hit valid ones).
WORDS = ("circle", "sine", "line", "spline", "none", "spring", "hunt_crossley", "ball",
         "drake_point", "nmpc", "impedance", "snopt", "ipopt", "rti", "clarabel", "osqp",
         "nominal", "zero_stiffness", "normal", "tangential", "axis", "runge_kutta2",
         "runge_kutta3", "runge_kutta5", "implicit_euler", "radau3")


def schema_keys(schema: type = Scenario, prefix: str = "") -> dict[str, typing.Any]:
    """Every dotted key of the schema and its type hint."""
    keys = {}
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            keys.update(schema_keys(hint, f"{prefix}{f.name}."))
        else:
            keys[prefix + f.name] = hint
    return keys


KEYS = schema_keys()

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10.0, max_value=10.0),
    st.sampled_from([0.0, -0.0, 1e-300, 1e-9, 1e-5, 0.5, 1.0, 3.0, 1e4, 1e6, 1e9, 1e300,
                     -1.0, -1e9]),
    st.integers(min_value=-10**6, max_value=10**6),
)
junk = st.one_of(st.text(max_size=6), st.none(), st.booleans(),
                 st.lists(st.integers(-3, 3), max_size=3),
                 st.dictionaries(st.sampled_from(["a", "b"]), st.integers(), max_size=1))


def values_for(hint) -> st.SearchStrategy:
    """Values of the key's own type, mixed with values of other types."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        (inner,) = [a for a in typing.get_args(hint) if a is not type(None)]
        return st.one_of(st.none(), values_for(inner))
    if origin is list:
        (inner,) = typing.get_args(hint)
        return st.one_of(st.lists(values_for(inner), max_size=4), junk)
    if hint is float:
        return st.one_of(numbers, numbers, junk)
    if hint is int:
        return st.one_of(st.integers(-5, 60), st.integers(-10**12, 10**12), numbers, junk)
    if hint is bool:
        return st.one_of(st.booleans(), junk)
    return st.one_of(st.sampled_from(WORDS), st.text(max_size=8), junk)


def to_yaml(value) -> str:
    """A drawn value as YAML text (NaN and inf included, at any depth)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(to_yaml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {to_yaml(v)}" for k, v in value.items()) + "}"
    return json.dumps(value)  # a quoted string


@st.composite
def overrides(draw):
    n = draw(st.integers(1, 3))
    keys = draw(st.lists(st.sampled_from(sorted(KEYS)), min_size=n, max_size=n, unique=True))
    return [f"{k}={to_yaml(draw(values_for(KEYS[k])))}" for k in keys]


class _WallCap(Exception):
    pass


def _on_alarm(signum, frame):
    raise _WallCap(f"a drawn run took longer than {WALL_CAP_S} s")


def run_cli(base: str, sets: list[str]) -> tuple[int, str, float, Path]:
    tmp = Path(tempfile.mkdtemp(prefix="mpfc-prop-"))
    argv = ["simulate", base, "--duration", str(DURATION_S), "--out", str(tmp / "run")]
    for s in sets:
        argv += ["--set", s]
    err = io.StringIO()
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, WALL_CAP_S)
    start = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    return rc, err.getvalue(), time.perf_counter() - start, tmp


def _reject_constant(name):
    raise AssertionError(f"summary.json holds {name}: not strict JSON")


def check_draw(base: str, sets: list[str]) -> None:
    rc, err, wall, tmp = run_cli(base, sets)
    event(f"exit {rc}")  # --hypothesis-show-statistics: how many draws ran, how many refused
    try:
        assert rc in (0, 2), (sets, rc, err)
        assert wall < WALL_CAP_S
        if rc == 2:
            errors = [ln for ln in err.splitlines() if ln.startswith("error: ")]
            assert len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], (sets, err)
            assert not (tmp / "run").exists()
        else:
            json.loads((tmp / "run" / "summary.json").read_text(),
                       parse_constant=_reject_constant)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow],
              print_blob=True)


@settings(max_examples=30, **COMMON)
@given(base=st.sampled_from(BASES), sets=overrides())
def test_random_values_for_every_key_exit_0_or_2_quickly(base, sets):
    check_draw(base, sets)


@pytest.mark.slow
@settings(max_examples=400, **COMMON)
@given(base=st.sampled_from(BASES), sets=overrides())
def test_random_values_for_every_key_many_draws(base, sets):
    check_draw(base, sets)


def test_every_schema_key_is_drawn():
    """The strategy covers the whole schema (a new key is drawn without editing this file)."""
    assert len(KEYS) > 60 and "robot.initial_q" in KEYS and "simulation.simulator" in KEYS
