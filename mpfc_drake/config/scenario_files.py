"""Where the shipped scenarios are: names and paths (diagrams/NAME.yaml)."""

from pathlib import Path as FsPath

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.config.limits import ConfigError


def scenario_names() -> list[str]:
    """Names of the scenarios shipped in diagrams/."""
    return sorted(p.stem for p in DIAGRAMS_DIR.glob("*.yaml"))


def resolve_scenario_path(name_or_path: str) -> FsPath:
    p = FsPath(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        if not p.is_file():
            raise ConfigError(f"scenario: {name_or_path} is not a file")
        return p
    candidate = DIAGRAMS_DIR / f"{name_or_path}.yaml"
    if candidate.exists():
        return candidate
    raise ConfigError(f"scenario: unknown scenario {name_or_path!r}; "
                      f"allowed: {', '.join(scenario_names())} or a path to a .yaml file")
