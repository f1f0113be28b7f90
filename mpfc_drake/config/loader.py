"""Loading: YAML text (duplicate keys refused) read by Drake's ``yaml_load_typed``.

A scenario is the schema's defaults, then the file read onto them, then each
``--set dotted.key=value`` read onto the result (``yaml_load_typed(defaults=...)``, the way
drake/examples/hardware_sim layers its files), then the checks of mpfc_drake.config.checks.
Drake refuses unknown keys and wrong types; its message is turned into one line naming the
full dotted key (ConfigError).
"""

import dataclasses
import math
import os
import re
import types
import typing
from typing import Any

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from mpfc_drake.config.checks import check_scenario, require
from mpfc_drake.config.limits import (
    MAX_DURATION_S,
    MAX_LIST_LENGTH,
    MAX_SCENARIO_BYTES,
    MAX_SCENARIO_ENTRIES,
    ConfigError,
)
from mpfc_drake.config.scenario_files import resolve_scenario_path
from mpfc_drake.config.schema import (
    ARM_JOINTS,
    LWR7_ARM,
    PLANAR_ARM,
    SIMULATION_ALIASES,
    Scenario,
    default_scenario,
)

# ----------------------------------------------------------------------------- YAML text


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses duplicate keys (pydrake's loader keeps the last one
    silently) and reads ``1e9`` as a number (YAML 1.2 floats; YAML 1.1 needs ``1.0e+9``)."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ConfigError(f"{key}: duplicate key (line {key_node.start_mark.line + 1})")
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


def check_text_size(size: int, what: str) -> None:
    """Refuse YAML text of more than MAX_SCENARIO_BYTES (``size`` [bytes]) before parsing it
    (PyYAML reads about 70 kB a second)."""
    if size > MAX_SCENARIO_BYTES:
        raise ConfigError(f"{what}: must have at most {MAX_SCENARIO_BYTES} bytes of YAML "
                          f"(MAX_SCENARIO_BYTES), got {size} bytes")
class Tagged:
    """A YAML value with a local tag (``!Uniform {min: 1, max: 2}``: a Drake schema
    distribution of ``randomization``), kept as written for yaml_load_typed."""

    def __init__(self, tag: str, value: Any):
        self.tag, self.value = tag, value

    def __repr__(self) -> str:  # as written, for the one-line errors
        if isinstance(self.value, dict):
            inner = ", ".join(f"{k}: {v!r}" for k, v in self.value.items())
            return f"{self.tag} {{{inner}}}"
        return f"{self.tag} {self.value!r}"


def _construct_tagged(loader: _StrictLoader, suffix: str, node: yaml.Node) -> Tagged:
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return Tagged("!" + suffix, value)


_StrictLoader.add_multi_constructor("!", _construct_tagged)


def load_yaml(text: str, what: str) -> Any:
    """Parse YAML text with duplicate keys refused (ConfigError naming ``what``); text over
    MAX_SCENARIO_BYTES is refused unread."""
    check_text_size(len(text.encode("utf-8", "surrogatepass")), what)
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"{what}: not valid YAML ({problem})") from None


def check_data_size(data: Any, root: str, prefix: str = "") -> None:
    """Refuse parsed YAML with a list or mapping of more than MAX_LIST_LENGTH entries or more
    than MAX_SCENARIO_ENTRIES values in all, before Drake reads it: every key counts, the
    ``_`` keys that yaml_load_typed drops too, and an alias at each use. ``root``: the
    name of the whole; ``prefix``: the dotted key of ``data`` ("" for a whole scenario)."""
    count = 0
    stack = [(data, prefix)]
    while stack:
        obj, key = stack.pop()
        count += 1
        if count > MAX_SCENARIO_ENTRIES:
            raise ConfigError(f"{root}: more than {MAX_SCENARIO_ENTRIES} values "
                              "(MAX_SCENARIO_ENTRIES; YAML aliases count at each use)")
        if isinstance(obj, list | dict):
            require(len(obj) <= MAX_LIST_LENGTH, key or root,
                    f"must have at most {MAX_LIST_LENGTH} entries", f"{len(obj)} entries")
            if isinstance(obj, dict):
                stack.extend((v, _join(key, k)) for k, v in obj.items())
            else:
                stack.extend((v, f"{key}[{i}]") for i, v in enumerate(obj))


# ----------------------------------------------------------------------------- typed loading

_WHAT = {float: ("a number", "numbers"), int: ("a whole number", "whole numbers"),
         bool: ("true or false", "true or false"), str: ("a string", "strings")}


def _fields(schema: Any) -> dict[str, Any]:
    """Key -> type of a dataclass or of a Drake config type (its ``__fields__``)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    return {f.name: f.type for f in schema.__fields__}


def _is_section(hint: Any) -> bool:
    return isinstance(hint, type) and (dataclasses.is_dataclass(hint)
                                       or hasattr(hint, "__fields__"))


def _unwrap(hint: Any) -> tuple[Any, bool]:
    """(T, True) for ``T | None``, else (hint, False)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return hint, False


def _describe(hint: Any, plural: bool = False) -> str:
    """What a key of type ``hint`` accepts, in words."""
    inner, optional = _unwrap(hint)
    if typing.get_origin(inner) is dict:  # randomization
        what = ("a mapping of dotted scenario keys to Drake schema distributions (!Uniform "
                "{min, max}, !Gaussian {mean, stddev}, !UniformDiscrete {values}, a number, "
                "!UniformVector, !GaussianVector)")
    elif typing.get_origin(inner) is list:
        (item,) = typing.get_args(inner)
        what = ("lists of " if plural else "a list of ") + _describe(item, plural=True)
    elif _is_section(inner):
        what = "mappings" if plural else "a mapping of keys"
    else:
        what = _WHAT.get(inner, (str(inner), str(inner)))[plural]
    return what + " or null" if optional else what


def _join(prefix: str, key: Any) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


def _check_shapes(value: Any, hint: Any, key: str, root: str) -> None:
    """Lists where lists are expected, mappings where sections are. yaml_load_typed (pydrake
    1.51) reads a string or a mapping given for a list as the list of its characters or
    keys (``'99'`` -> [9.0, 9.0]) and fails an assert on a scalar given for a section."""
    inner, optional = _unwrap(hint)
    if value is None and optional:
        return
    if typing.get_origin(inner) is list:
        require(isinstance(value, list), key or root, f"must be {_describe(hint)}", value)
        (item,) = typing.get_args(inner)
        for i, v in enumerate(value):
            _check_shapes(v, item, f"{key}[{i}]", root)
    elif _is_section(inner):
        require(isinstance(value, dict), key or root, "must be a mapping of keys", value)
        fields = _fields(inner)
        for k, v in value.items():
            if k in fields:
                _check_shapes(v, fields[k], _join(key, k), root)


class _Dumper(yaml.SafeDumper):
    """safe_dump that also writes NumPy scalars (a script's scenario_from_dict) as numbers."""


_Dumper.add_multi_representer(np.floating, lambda d, x: d.represent_float(float(x)))
_Dumper.add_multi_representer(np.integer, lambda d, x: d.represent_int(int(x)))


def _represent_tagged(dumper: _Dumper, x: Tagged) -> yaml.Node:
    if isinstance(x.value, dict):
        return dumper.represent_mapping(x.tag, x.value)
    if isinstance(x.value, list):
        return dumper.represent_sequence(x.tag, x.value)
    return dumper.represent_scalar(x.tag, str(x.value))


_Dumper.add_representer(Tagged, _represent_tagged)


def _typed(schema: Any, data: dict, defaults: Any = None, required: bool = False) -> Any:
    return yaml_load_typed(schema=schema, data=yaml.dump(data, Dumper=_Dumper),
                           defaults=defaults, allow_schema_with_no_yaml=not required)


_DRAKE_ERRORS = (RuntimeError, ValueError, TypeError, AssertionError, AttributeError,
                 yaml.YAMLError)  # YAMLError: a value safe_dump cannot write (a script's object)


def _explain(schema: Any, data: dict, prefix: str, required: bool) -> str | None:
    """The first key of ``data`` that yaml_load_typed refuses, as one line (None: none)."""
    fields = _fields(schema)
    for k, v in data.items():
        key = _join(prefix, k)
        if k not in fields:
            return f"{key}: unknown key; allowed: {', '.join(fields)}"
        inner, _ = _unwrap(fields[k])
        item = typing.get_args(inner)[0] if typing.get_origin(inner) is list else None
        if _is_section(inner) and isinstance(v, dict):
            why = _explain(inner, v, key, required)
        elif _is_section(item) and isinstance(v, list):
            why = next((w for i, x in enumerate(v)
                        if (w := _explain(item, x, f"{key}[{i}]", required))), None)
        else:
            try:
                _typed(schema, {k: v})
                why = None
            except _DRAKE_ERRORS:
                why = f"{key}: must be {_describe(fields[k])}, got {v!r}"
        if why:
            return why
    missing = [k for k, h in fields.items() if k not in data and not _unwrap(h)[1]]
    if required and missing:
        return f"{_join(prefix, missing[0])}: missing key; required keys are {', '.join(fields)}"
    return None


def load_typed(schema: Any, data: Any, defaults: Any = None, required: bool = False,
               root: str = "scenario") -> Any:
    """``data`` (parsed YAML) read into ``schema`` by Drake's yaml_load_typed onto a copy of
    ``defaults`` (None: the schema's defaults); ``required``: every key not ``T | None``
    must be given. Raises ConfigError naming the first refused key (``root``: the name of
    the whole document)."""
    _check_shapes(data, schema, "", root)
    try:
        return _typed(schema, data, defaults, required)
    except _DRAKE_ERRORS as e:
        why = _explain(schema, data, "", required)
        raise ConfigError(why or f"{root}: {str(e).splitlines()[0]}") from None


# ----------------------------------------------------------------------------- scenarios


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``dotted.key=value`` (value as YAML, so numbers and lists work)."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or "" in key.split("."):
        raise ConfigError(f"--set {text}: expected dotted.key=value")
    return key, load_yaml(raw, key)


def _nested(dotted: str, value: Any) -> dict:
    """``a.b=v`` as the mapping {a: {b: v}}; ``randomization.a.b=v`` as {randomization:
    {a.b: v}} (its keys are dotted scenario keys)."""
    if dotted.startswith("randomization."):
        return {"randomization": {dotted[len("randomization."):]: value}}
    for part in reversed(dotted.split(".")):
        value = {part: value}
    return value


def _resolve_aliases(data: dict) -> dict:
    """``data`` with the simulation section's former keys (SIMULATION_ALIASES) moved to the
    Drake config keys they stand for; both given: ConfigError naming the two."""
    sim = data.get("simulation")
    if not isinstance(sim, dict) or not any(k in sim for k in SIMULATION_ALIASES):
        return data
    sim = dict(sim)
    for old, (section, key) in SIMULATION_ALIASES.items():
        inner = sim.get(section) or {}
        if old in sim and isinstance(inner, dict):
            require(key not in inner, f"simulation.{old}", f"is simulation.{section}.{key} "
                    "(its former key): give one of the two", sim[old])
            sim[section] = {**inner, key: sim.pop(old)}
    return {**data, "simulation": sim}


def _alias_key(dotted: str) -> str:
    """A dotted override key with a former simulation key replaced (SIMULATION_ALIASES)."""
    head, _, rest = dotted.partition(".")
    if head == "simulation" and rest in SIMULATION_ALIASES:
        return "simulation." + ".".join(SIMULATION_ALIASES[rest])
    return dotted


def arm_name(value: Any, key: str = "arm") -> str:
    """The arm (a name of ARM_JOINTS) a file's top-level ``arm`` value gives: its name, or
    ``{joints: [...]}`` listing its active joints; anything else is refused."""
    joints = ", ".join(f"{{joints: {list(j)}}}" for j in ARM_JOINTS.values())
    if isinstance(value, dict):
        require(list(value) == ["joints"], key, "must be a mapping of the one key joints",
                value)
        given = value["joints"]
        for name, active in ARM_JOINTS.items():
            if isinstance(given, list) and all(type(j) is int for j in given) \
                    and tuple(given) == active:
                return name
        require(False, f"{key}.joints", "must be [2, 4] (the thesis's planar configuration) "
                "or [1, 2, 3, 4, 5, 6, 7] (all seven)", given)
    require(isinstance(value, str) and value in ARM_JOINTS, key,
            f"must be {LWR7_ARM} or {PLANAR_ARM} (or {joints}; absent: the planar two-joint "
            "arm)", value)
    return value


def arm_of_data(data: Any) -> str:
    """The arm of a parsed scenario file: its top-level ``arm`` (arm_name), else planar."""
    if not isinstance(data, dict) or "arm" not in data:
        return PLANAR_ARM
    return arm_name(data["arm"])


def _arm_data(data: dict, arm: str) -> dict:
    """``data`` with its ``arm`` value (arm_name: a name or ``{joints: [...]}``) as the
    arm's name; an arm other than ``arm`` (the file's, whose defaults the scenario has) is
    refused."""
    name = arm_name(data["arm"])
    other = f"a seven-joint file says arm: {LWR7_ARM}" if arm == PLANAR_ARM else \
        "a planar file has no arm"
    require(name == arm, "arm", f"must be {arm} in a {_ARM_WORDS[arm]} scenario (its "
            f"defaults are that arm's; {other})", data["arm"])
    return {**data, "arm": name}


_ARM_WORDS = {PLANAR_ARM: "planar", LWR7_ARM: "seven-joint"}


def scenario_from_dict(data: dict | None, overrides: list[str] | tuple[str, ...] = ()
                       ) -> Scenario:
    """A checked Scenario of either arm from a parsed mapping, the one loading path: the
    defaults of its arm (default_scenario; its ``arm``, absent: planar), then ``data``, then
    each ``dotted.key=value`` override, each read by yaml_load_typed (former keys read as
    the keys they stand for; ``arm`` as _arm_data reads it), then check_scenario."""
    data = _resolve_aliases(data if data is not None else {})
    check_data_size(data, "scenario")
    arm = arm_of_data(data)
    if "arm" in data:
        data = _arm_data(data, arm)
    scenario = load_typed(Scenario, data, defaults=default_scenario(arm))
    for text in overrides:
        key, value = parse_override(text)
        key = _alias_key(key)
        if key.startswith("_"):  # yaml_load_typed drops root keys with _ (YAML templates)
            raise ConfigError(f"{key}: unknown key (a key with _ is a YAML template)")
        check_data_size(value, key, key)
        override = _nested(key, value)
        if key.partition(".")[0] == "arm":
            override = _arm_data(override, arm)
        scenario = load_typed(Scenario, override, defaults=scenario)
    check_scenario(scenario)
    return scenario


def read_scenario_file(name_or_path: str) -> dict:
    """The parsed mapping of a scenario file (diagrams/NAME.yaml or a path), with ``name``
    defaulting to the file's stem."""
    path = resolve_scenario_path(name_or_path)
    try:
        with open(path, "rb") as f:  # no more than the limit read, whatever the file is
            check_text_size(os.fstat(f.fileno()).st_size, path.name)
            raw = f.read(MAX_SCENARIO_BYTES + 1)
        check_text_size(len(raw), path.name)
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path.name}: cannot read a UTF-8 YAML file "
                          f"({type(e).__name__})") from None
    if "\0" in text:
        raise ConfigError(f"{path.name}: a binary file, not a YAML scenario")
    data = load_yaml(text, path.name)
    if data is None:
        raise ConfigError(f"{path.name}: the scenario file is empty (give at least a path: "
                          "section)")
    if not isinstance(data, dict):
        raise ConfigError(f"{path.name}: must be a mapping of scenario keys, "
                          f"got a {type(data).__name__}")
    data.setdefault("name", path.stem)
    return data


#: The former names of scenario_from_dict and check_scenario (either arm).
scenario_from_data = scenario_from_dict
check_any_scenario = check_scenario


def load_scenario(name_or_path: str, overrides: list[str] | tuple[str, ...] = ()
                  ) -> Scenario:
    """A scenario of either arm by name (diagrams/NAME.yaml) or file path, overrides applied
    (the file's ``arm``: its defaults and checks)."""
    return scenario_from_dict(read_scenario_file(name_or_path), overrides)


#: The former name of load_scenario (either arm).
load_any_scenario = load_scenario


def load_planar_scenario(name_or_path: str, overrides: list[str] | tuple[str, ...] = ()
                         ) -> Scenario:
    """A planar scenario by name or path, overrides applied, for the commands that take the
    planar two-joint arm only (compare, identify); a seven-joint file
    (``arm: lwr7``) is refused with one line."""
    data = read_scenario_file(name_or_path)
    if arm_of_data(data) != PLANAR_ARM:
        raise ConfigError(f"scenario: {data['name']} is a seven-joint LWR IV scenario (arm: "
                          "lwr7): `mpfc-drake simulate` runs it; this command takes the planar "
                          "two-joint scenarios")
    return scenario_from_dict(data, overrides)


def set_duration(scenario: Scenario, duration: float | None,
                 key: str = "--duration") -> None:
    """Replace simulation.duration by a command-line ``duration`` [s] (None: keep it) and
    check the scenario again (the run bounds depend on it)."""
    if duration is None:
        return
    require(math.isfinite(duration) and 0.0 < duration <= MAX_DURATION_S, key,
             f"must be > 0 and <= {MAX_DURATION_S:g} s", duration)
    scenario.simulation.duration = float(duration)
    check_any_scenario(scenario)


def dump_scenario(scenario: Scenario) -> str:
    """The resolved scenario as YAML (every key, defaults included)."""
    return yaml_dump_typed(scenario)
