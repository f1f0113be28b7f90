"""Scenario schema: dataclasses (and Drake's config types) loaded with ``yaml_load_typed``.

A scenario names the arm, the path, the surface and environment, the sensors, the
controller and the admittance: one schema for both arms, each arm with its defaults.
Every number of SPEC has a key here, with its unit in the docstring.
Loading is Drake's: the YAML file read by ``yaml_load_typed`` onto the defaults of its
arm, then each ``--set dotted.key=value`` override read onto the result (``defaults=``),
then the range and cross-key checks. Bad input raises :class:`ConfigError` with one line
naming the key and what is allowed, before anything is simulated.

Modules: ``schema`` (the dataclasses), ``loader`` (YAML, ``yaml_load_typed``, overrides),
``checks`` (the hand-written range and cross-key checks), ``scenario_files`` (where the
shipped scenarios are), ``limits`` (ConfigError and the limits: their one source).
"""

from mpfc_drake.config.checks import check_scenario
from mpfc_drake.config.limits import ConfigError
from mpfc_drake.config.loader import (
    dump_scenario,
    load_any_scenario,
    load_planar_scenario,
    load_scenario,
    load_typed,
    load_yaml,
    read_scenario_file,
    scenario_from_data,
    scenario_from_dict,
    set_duration,
)
from mpfc_drake.config.scenario_files import resolve_scenario_path, scenario_names
from mpfc_drake.config.schema import (
    ARM_DEFAULTS,
    ARM_JOINTS,
    FAULT_KINDS,
    INTEGRATORS,
    AdmittanceConfig,
    ControllerConfig,
    EnvironmentConfig,
    FaultConfig,
    ForceSensorConfig,
    PathConfig,
    RobotConfig,
    Scenario,
    SimulationConfig,
    StiffnessEstimatorConfig,
    SurfaceConfig,
    VelocityEstimatorConfig,
    default_scenario,
)

#: The schema (every section of a scenario, either arm's defaults) and its loading.
__all__ = [
    "ARM_DEFAULTS", "ARM_JOINTS", "FAULT_KINDS", "INTEGRATORS", "AdmittanceConfig",
    "ConfigError", "ControllerConfig", "EnvironmentConfig", "FaultConfig", "ForceSensorConfig",
    "PathConfig", "RobotConfig", "Scenario", "SimulationConfig", "StiffnessEstimatorConfig",
    "SurfaceConfig", "VelocityEstimatorConfig", "check_scenario", "default_scenario",
    "dump_scenario", "load_any_scenario", "load_planar_scenario", "load_scenario", "load_typed",
    "load_yaml", "read_scenario_file", "resolve_scenario_path", "scenario_from_data",
    "scenario_from_dict", "scenario_names", "set_duration",
]
