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
shipped scenarios are). The limits below are their one source.
"""

from mpfc_drake.config.checks import check_scenario
from mpfc_drake.config.limits import (
    DISCRETE_CONTACT_MASS_KG,
    MAX_ABS_VALUE,
    MAX_DAMPING,
    MAX_DELAY_STEPS,
    MAX_DURATION_S,
    MAX_HORIZON_STEPS,
    MAX_INTEGRATOR_SUBSTEPS,
    MAX_LIST_LENGTH,
    MAX_NOISE_STD_N,
    MAX_PERIOD_S,
    MAX_SAMPLES,
    MAX_SCENARIO_BYTES,
    MAX_SCENARIO_ENTRIES,
    MAX_SEED,
    MAX_SOLVER_ITERATIONS,
    MAX_STIFFNESS_N_PER_M,
    MIN_ACCURACY,
    MIN_INTEGRATOR_STEP_S,
    MIN_NOISE_LIMIT_N,
    MIN_PERIOD_S,
    MIN_SMOOTHING_VELOCITY,
    MIN_VELOCITY_CUTOFF_HZ,
    ConfigError,
)
from mpfc_drake.config.loader import (
    check_any_scenario,
    dump_scenario,
    load_any_scenario,
    load_planar_scenario,
    load_scenario,
    load_typed,
    load_yaml,
    parse_override,
    read_scenario_file,
    scenario_from_data,
    scenario_from_dict,
    set_duration,
)
from mpfc_drake.config.scenario_files import resolve_scenario_path, scenario_names
from mpfc_drake.config.schema import (
    ARM_DEFAULTS,
    ARM_JOINTS,
    CONTROLLER_KINDS,
    FAULT_KINDS,
    INTEGRATORS,
    TWO_PI,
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

__all__ = [
    "ARM_DEFAULTS", "ARM_JOINTS", "CONTROLLER_KINDS", "FAULT_KINDS", "INTEGRATORS", "TWO_PI",
    "AdmittanceConfig",
    "ConfigError", "ControllerConfig", "EnvironmentConfig", "FaultConfig", "ForceSensorConfig",
    "PathConfig", "RobotConfig", "Scenario", "SimulationConfig", "StiffnessEstimatorConfig",
    "SurfaceConfig", "VelocityEstimatorConfig", "default_scenario", "check_scenario",
    "dump_scenario", "load_planar_scenario",
    "load_scenario", "load_typed", "load_yaml", "parse_override", "load_any_scenario",
    "read_scenario_file",
    "resolve_scenario_path", "scenario_from_dict", "scenario_from_data", "check_any_scenario",
    "scenario_names", "set_duration",
    "MAX_DURATION_S",
    "MIN_NOISE_LIMIT_N",
    "MIN_VELOCITY_CUTOFF_HZ",
    "MAX_SAMPLES",
    "MIN_PERIOD_S",
    "MAX_PERIOD_S",
    "MAX_HORIZON_STEPS",
    "MAX_INTEGRATOR_SUBSTEPS",
    "MAX_SOLVER_ITERATIONS",
    "MIN_INTEGRATOR_STEP_S",
    "MIN_ACCURACY",
    "MAX_DELAY_STEPS",
    "MAX_STIFFNESS_N_PER_M",
    "MAX_DAMPING",
    "MIN_SMOOTHING_VELOCITY",
    "MAX_ABS_VALUE",
    "MAX_LIST_LENGTH",
    "MAX_SCENARIO_BYTES",
    "MAX_SCENARIO_ENTRIES",
    "MAX_NOISE_STD_N",
    "DISCRETE_CONTACT_MASS_KG",
    "MAX_SEED",
]
