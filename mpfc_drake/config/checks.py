"""The hand-written checks: ranges and cross-key rules the schema's types cannot say.

Types, unknown keys and defaults are Drake's ``yaml_load_typed`` (mpfc_drake.config.loader);
what is left here is what a value may be: finite, in range, consistent with the other keys,
and a run that stays bounded. Each check raises ConfigError with one line naming the key.
"""

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from mpfc_drake.config.distributions import check_randomization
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
    MAX_SEED,
    MAX_SOLVER_ITERATIONS,
    MAX_STIFFNESS_N_PER_M,
    MAX_SURFACE_OFFSET_M,
    MIN_ACCURACY,
    MIN_INTEGRATOR_STEP_S,
    MIN_NOISE_LIMIT_N,
    MIN_PERIOD_S,
    MIN_SMOOTHING_VELOCITY,
    MIN_VELOCITY_CUTOFF_HZ,
    ConfigError,
)
from mpfc_drake.config.schema import (
    ARM_JOINTS,
    CONTROLLER_KINDS,
    FAULT_KINDS,
    INTEGRATORS,
    LWR7_ARM,
    PLANAR_ARM,
    PLANT_CHOICES,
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
)


def require(ok: bool, key: str, allowed: str, value: Any) -> None:
    """Raise ConfigError "key: allowed, got value" unless ok."""
    if not ok:
        raise ConfigError(f"{key}: {allowed}, got {value!r}")


def _choice(key: str, value: str, choices: tuple[str, ...]) -> None:
    require(value in choices, key, "must be one of " + " | ".join(choices), value)


def _positive(key: str, value: float, allow_zero: bool = False) -> None:
    ok = value >= 0.0 if allow_zero else value > 0.0
    require(ok and math.isfinite(value), key, ">= 0" if allow_zero else "must be > 0", value)


def _vector(key: str, value: list, n: int) -> None:
    require(len(value) == n, key, f"must be a list of {n} numbers", value)


def _in_range(key: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    require(lo <= value <= hi, key, f"must be in [{lo:g}, {hi:g}]{unit}", value)


def _check_finite(obj: Any, prefix: str) -> None:
    """Every number of a section finite and at most MAX_ABS_VALUE in magnitude; every list
    at most MAX_LIST_LENGTH long (walks nested lists); every string UTF-8 text."""
    if isinstance(obj, str):  # Drake's names are UTF-8: a lone surrogate crashed set_name
        require(obj == obj.encode("utf-8", "replace").decode("utf-8"), prefix,
                "must be UTF-8 text", obj)
        return
    if isinstance(obj, bool) or obj is None:
        return
    if isinstance(obj, int | float):
        require(math.isfinite(obj) and abs(obj) <= MAX_ABS_VALUE, prefix,
                 f"must be a finite number of magnitude <= {MAX_ABS_VALUE:g}", obj)
    elif isinstance(obj, list):
        require(len(obj) <= MAX_LIST_LENGTH, prefix, f"must have at most {MAX_LIST_LENGTH} "
                 "entries", f"{len(obj)} entries")
        for i, x in enumerate(obj):
            _check_finite(x, f"{prefix}[{i}]")
    elif dataclasses.is_dataclass(obj) or hasattr(obj, "__fields__"):  # Drake's config types
        for f in (dataclasses.fields(obj) if dataclasses.is_dataclass(obj) else obj.__fields__):
            _check_finite(getattr(obj, f.name), f"{prefix}.{f.name}" if prefix else f.name)


def check_path(path: PathConfig) -> None:
    """The planar arm's path section: a curve in the arm's plane."""
    _choice("path.kind", path.kind, ("circle", "sine", "line", "spline"))
    _vector("path.center", path.center, 2)
    _vector("path.start", path.start, 2)
    _vector("path.end", path.end, 2)
    _positive("path.radius", path.radius)
    _positive("path.amplitude", path.amplitude, allow_zero=True)
    if path.kind == "spline":
        require(len(path.points) >= 3 and all(len(p) == 2 for p in path.points),
                 "path.points", "must be a list of at least 3 [y1, y2] points", path.points)
    if path.kind == "line":
        require(path.start != path.end, "path.end", "must differ from path.start", path.end)
    require(1 <= path.laps <= 100, "path.laps", "must be a whole number in [1, 100]",
             path.laps)
    closed = path.kind == "circle" and abs(path.theta_max - path.theta_min - TWO_PI) < 1e-9
    require(path.laps == 1 or closed, "path.laps",
             "may exceed 1 only on a closed path (a circle with theta_max - theta_min = 2 pi)",
             path.laps)


def _unit_vector(key: str, v: list[float]) -> None:
    _vector(key, v, 3)
    require(abs(math.sqrt(sum(x * x for x in v)) - 1.0) <= 1e-9, key, "must be a unit vector",
            v)


def check_space_path(path: PathConfig, surface: SurfaceConfig) -> None:
    """The seven-joint arm's path and surface sections: a curve in the base frame, on the
    ball or the table it names."""
    _choice("surface.kind", surface.kind, ("none", "ball", "table"))
    _vector("surface.center", surface.center, 3)
    _positive("surface.radius", surface.radius)
    _vector("surface.point", surface.point, 3)
    _unit_vector("surface.normal", surface.normal)
    _choice("path.kind", path.kind, ("helix", "latitude_circle", "line"))
    for key in ("center", "start", "end"):
        _vector(f"path.{key}", getattr(path, key), 3)
    _positive("path.radius", path.radius)
    require(0.0 < path.polar_angle_deg < 180.0, "path.polar_angle_deg",
            "must be in (0, 180) deg", path.polar_angle_deg)
    require(path.laps == 1, "path.laps", "must be 1 on the seven-joint arm", path.laps)
    require(not path.points, "path.points", "must be empty on the seven-joint arm (a planar "
            "spline's)", path.points)
    needs = {"latitude_circle": "ball", "line": "table"}
    if path.kind in needs:
        require(surface.kind == needs[path.kind], "surface.kind",
                f"must be {needs[path.kind]} for path.kind {path.kind} (the path lies on it)",
                surface.kind)


def check_environment(env: EnvironmentConfig, kinds: tuple[str, ...]) -> None:
    """The environment section (``kinds``: the arm's contact laws)."""
    _choice("environment.kind", env.kind, kinds)
    _positive("environment.stiffness", env.stiffness)
    require(env.stiffness <= MAX_STIFFNESS_N_PER_M, "environment.stiffness",
             f"must be <= {MAX_STIFFNESS_N_PER_M:g} N/m", env.stiffness)
    _positive("environment.damping", env.damping, allow_zero=True)
    require(env.damping <= MAX_DAMPING, "environment.damping",
             f"must be <= {MAX_DAMPING:g}", env.damping)
    _positive("environment.hunt_crossley_exponent", env.hunt_crossley_exponent)
    _in_range("environment.hunt_crossley_exponent", env.hunt_crossley_exponent, 0.1, 10.0)
    _positive("environment.friction", env.friction, allow_zero=True)
    _in_range("environment.friction", env.friction, 0.0, 10.0)
    require(env.friction_smoothing_velocity >= MIN_SMOOTHING_VELOCITY,
             "environment.friction_smoothing_velocity",
             f"must be >= {MIN_SMOOTHING_VELOCITY:g} m/s", env.friction_smoothing_velocity)
    require(env.side in (1.0, -1.0), "environment.side", "must be 1 or -1", env.side)
    require(0.0 <= env.stiffness_amplitude < env.stiffness,
             "environment.stiffness_amplitude", "must be in [0, environment.stiffness)",
             env.stiffness_amplitude)
    _positive("environment.stiffness_frequency", env.stiffness_frequency, allow_zero=True)
    require(len(env.depth_table) == len(env.stiffness_table) >= 1,
             "environment.stiffness_table", "must have one entry per depth_table entry",
             env.stiffness_table)
    depths = env.depth_table
    require(all(b > a for a, b in zip(depths[:-1], depths[1:], strict=True))
             and depths[0] > 0, "environment.depth_table",
             "must be positive and strictly increasing", env.depth_table)
    require(all(0 < k <= MAX_STIFFNESS_N_PER_M for k in env.stiffness_table),
             "environment.stiffness_table", f"must be in (0, {MAX_STIFFNESS_N_PER_M:g}] N/m",
             env.stiffness_table)
    _in_range("environment.surface_offset", env.surface_offset, -MAX_SURFACE_OFFSET_M,
              MAX_SURFACE_OFFSET_M, " m")
    _positive("environment.radius_variation", env.radius_variation, allow_zero=True)
    _in_range("environment.radius_variation", env.radius_variation, 0.0, MAX_SURFACE_OFFSET_M,
              " m")
    _environment_schedule(env)


def _environment_schedule(env: EnvironmentConfig) -> None:
    key, sched = "environment.stiffness_schedule", env.stiffness_schedule
    if not sched:
        return
    require(env.kind in ("spring", "hunt_crossley", "ball"), key,
             "needs environment.kind spring | hunt_crossley | ball", env.kind)
    require(all(len(e) == 2 for e in sched), key, "must be a list of [time_s, stiffness] "
             "pairs", sched)
    times, ks = [e[0] for e in sched], [e[1] for e in sched]
    require(all(math.isfinite(t) for t in times) and times[0] >= 0.0
             and all(b > a for a, b in zip(times[:-1], times[1:], strict=True)), key,
             "times must be finite, >= 0 and strictly increasing", sched)
    require(all(math.isfinite(k) and k > 0.0 for k in ks), key,
             "stiffnesses must be finite and > 0", sched)
    require(env.stiffness_amplitude < min(ks), "environment.stiffness_amplitude",
             "must be below every stiffness of environment.stiffness_schedule",
             env.stiffness_amplitude)


def check_robot(robot: RobotConfig, joints: int) -> None:
    """The robot section of an arm of ``joints`` active joints (planar: 2, elbow +-1)."""
    _positive("robot.tool_length", robot.tool_length, allow_zero=True)
    for key in ("friction_viscous", "friction_coulomb"):
        _vector(f"robot.{key}", getattr(robot, key), joints)
        for i, x in enumerate(getattr(robot, key)):
            _positive(f"robot.{key}[{i}]", x, allow_zero=True)
    require(robot.friction_smoothing_velocity >= MIN_SMOOTHING_VELOCITY,
             "robot.friction_smoothing_velocity",
             f"must be >= {MIN_SMOOTHING_VELOCITY:g} rad/s", robot.friction_smoothing_velocity)
    _positive("robot.model_friction_scale", robot.model_friction_scale, allow_zero=True)
    require(len(robot.initial_q) in (0, joints), "robot.initial_q",
             f"must be empty or a list of {joints} numbers", robot.initial_q)
    require(robot.elbow in (1.0, -1.0), "robot.elbow", "must be 1 or -1", robot.elbow)
    if joints == 2:
        require(not robot.posture, "robot.posture", "must be empty on the planar arm (two "
                "joints, no redundancy; controller.posture holds the cost's)", robot.posture)
    else:
        require(len(robot.posture) in (0, joints), "robot.posture",
                f"must be empty or a list of {joints} angles [rad]", robot.posture)
        require(robot.elbow == 1.0, "robot.elbow", "must be 1 on the seven-joint arm (the "
                "planar inverse kinematics' branch; robot.posture resolves this arm's start)",
                robot.elbow)


def check_force_sensor(sensor: ForceSensorConfig) -> None:
    require(0 <= sensor.delay_steps <= MAX_DELAY_STEPS, "force_sensor.delay_steps",
             f"must be a whole number of samples in [0, {MAX_DELAY_STEPS}]", sensor.delay_steps)
    require(0 <= sensor.seed <= MAX_SEED, "force_sensor.seed", f"must be in [0, {MAX_SEED}]",
             sensor.seed)
    _positive("force_sensor.noise_std", sensor.noise_std, allow_zero=True)
    require(sensor.noise_std <= MAX_NOISE_STD_N, "force_sensor.noise_std",
             f"must be <= {MAX_NOISE_STD_N:g} N", sensor.noise_std)


def check_velocity_estimator(estimator: VelocityEstimatorConfig) -> None:
    _positive("velocity_estimator.cutoff_frequency", estimator.cutoff_frequency)


def check_delay_settings(c) -> None:
    """The force-delay keys of a controller section (the planar and the seven-joint one)."""
    _choice("controller.delay_compensation_method", c.delay_compensation_method,
            ("force_shift", "forward_simulation"))
    _in_range("controller.contact_torque_lowpass", c.contact_torque_lowpass, 0.0, 100.0,
              " force delays")


@dataclass(frozen=True)
class ControllerShape:
    """What a controller section (ControllerConfig) holds on one arm."""

    joints: int
    """n: the actuated joints (u, q, q' one each)."""
    task_dim: int
    """m: the tool point's coordinates (the path error e)."""
    kinds: tuple[str, ...]
    """The controller.kind values the arm's stack builds."""
    solvers: tuple[str, ...]
    """The controller.solver values."""
    limits_from_urdf: bool = False
    """True: the OCP's joint bounds are the URDF's limits (controller.q_bound, v_bound,
    u_bound stay empty) and the posture is robot.posture (controller.posture empty)."""


#: The thesis's planar configuration: joints 2 and 4, the tool point in the arm's plane.
PLANAR_CONTROLLER = ControllerShape(len(ARM_JOINTS[PLANAR_ARM]), 2, CONTROLLER_KINDS,
                                    ("snopt", "ipopt", "rti"))
#: The seven-joint arm: the NMPC on all seven joints, a 3-D tool point, the URDF's limits.
LWR7_CONTROLLER = ControllerShape(len(ARM_JOINTS[LWR7_ARM]), 3, ("nmpc",), ("rti", "snopt"),
                                  limits_from_urdf=True)


def check_controller(c: ControllerConfig, shape: ControllerShape = PLANAR_CONTROLLER) -> None:
    """The controller section of either arm (``shape``: its joints, task dimension and
    choices)."""
    n, m = shape.joints, shape.task_dim
    _choice("controller.kind", c.kind, shape.kinds)
    _choice("controller.solver", c.solver, shape.solvers)
    _choice("controller.qp_solver", c.qp_solver, ("clarabel", "osqp"))
    check_delay_settings(c)
    _choice("controller.input_cost_reference", c.input_cost_reference,
            ("held_force", "zero"))
    _in_range("controller.period", c.period, MIN_PERIOD_S, MAX_PERIOD_S, " s")
    require(1 <= c.horizon_steps <= MAX_HORIZON_STEPS, "controller.horizon_steps",
             f"must be in [1, {MAX_HORIZON_STEPS}]", c.horizon_steps)
    bounds = ("q_bound", "v_bound", "u_bound")
    if shape.limits_from_urdf:
        for key in (*bounds, "posture"):
            require(not getattr(c, key), f"controller.{key}", "must be empty on this arm "
                    "(its bounds: the URDF's limits times controller.limit_fraction; its "
                    "posture: robot.posture)", getattr(c, key))
        bounds = ()
    sizes = {"weights_w": m + 1, "weights_r": n + 1, **dict.fromkeys(bounds, n),
             "theta_dot_bounds": 2, "theta_ddot_bounds": 2}
    for key, size in sizes.items():
        _vector(f"controller.{key}", getattr(c, key), size)
    for key in ("weights_w", "weights_r", *bounds):
        for i, x in enumerate(getattr(c, key)):
            _positive(f"controller.{key}[{i}]", x)
    for key in ("weights_joint_velocity", "weights_posture"):  # redundancy (ocp/cost.py)
        value = getattr(c, key)
        require(len(value) in (0, n), f"controller.{key}",
                f"must be empty or {n} weights >= 0 (one a joint)", value)
        for i, x in enumerate(value):
            _positive(f"controller.{key}[{i}]", x, allow_zero=True)
    if not shape.limits_from_urdf:
        require(len(c.posture) == (n if c.weights_posture else len(c.posture)),
                "controller.posture", f"must have {n} joint positions [rad] with "
                "controller.weights_posture", c.posture)
    for key in ("theta_dot_bounds", "theta_ddot_bounds"):
        lo, hi = getattr(c, key)
        # the run starts at rest (theta' = 0) and must be able to stay there
        require(lo <= 0.0 <= hi, f"controller.{key}",
                 "must be [lower, upper] with lower <= 0 <= upper (the start at rest)",
                 [lo, hi])
    require(1 <= c.integrator_substeps <= MAX_INTEGRATOR_SUBSTEPS,
             "controller.integrator_substeps", f"must be in [1, {MAX_INTEGRATOR_SUBSTEPS}]",
             c.integrator_substeps)
    require(1 <= c.max_iterations <= MAX_SOLVER_ITERATIONS, "controller.max_iterations",
             f"must be in [1, {MAX_SOLVER_ITERATIONS}]", c.max_iterations)
    _positive("controller.impedance_stiffness", c.impedance_stiffness)
    _positive("controller.impedance_damping_ratio", c.impedance_damping_ratio)
    _positive("controller.impedance_mass", c.impedance_mass)
    _positive("controller.impedance_force_gain", c.impedance_force_gain, allow_zero=True)
    _positive("controller.path_speed", c.path_speed, allow_zero=True)
    _positive("controller.force_weight", c.force_weight)
    if c.kind == "predictive_impedance":
        require(c.solver == "rti", "controller.solver",
                 "must be rti for controller.kind predictive_impedance (its force row is "
                 "in the real-time iteration's Gauss-Newton cost)", c.solver)


def check_controller_run(s) -> None:
    """The controller's cross-key rules against the path and the run (either arm's
    scenario): the horizon at most 1 s, the plant's step within a period, theta_0 on the
    path, a bounded run."""
    c, sim = s.controller, s.simulation
    require(c.period * c.horizon_steps <= 1.0, "controller.horizon_steps",
             "horizon_steps * period must be <= 1 s", c.horizon_steps)
    require(sim.plant.time_step <= c.period, "simulation.plant.time_step",
             f"must be <= controller.period ({c.period})", sim.plant.time_step)
    if c.theta_initial is not None:
        lo, hi = s.path.parameter_range()
        require(lo <= c.theta_initial <= hi,
                 "controller.theta_initial", "must lie in [path.theta_min, path.theta_max]",
                 c.theta_initial)
    require(sim.duration is not None or c.theta_dot_bounds[1] > 0,
             "simulation.duration", "must be given when controller.theta_dot_bounds[1] is 0 "
             "(the whole path would take forever)", sim.duration)
    samples = s.duration_s / c.period
    require(samples <= MAX_SAMPLES, "simulation.duration",
             f"must be <= {MAX_SAMPLES} controller periods ({MAX_SAMPLES * c.period:g} s)",
             s.duration_s)


def check_stiffness_estimator(est: StiffnessEstimatorConfig) -> None:
    p = "admittance.estimator."
    _positive(p + "stiffness_rate", est.stiffness_rate, allow_zero=True)
    _positive(p + "surface_rate", est.surface_rate, allow_zero=True)
    _positive(p + "initial_stiffness_std", est.initial_stiffness_std)
    _positive(p + "initial_surface_std", est.initial_surface_std)
    if est.force_std is not None:
        _positive(p + "force_std", est.force_std)
    _positive(p + "min_force", est.min_force, allow_zero=True)
    _positive(p + "change_window", est.change_window)
    _positive(p + "change_threshold", est.change_threshold)


def check_admittance(adm: AdmittanceConfig, kinds: tuple[str, ...],
                     directions: tuple[str, ...]) -> None:
    """The admittance section (``kinds``, ``directions``: the arm's)."""
    _choice("admittance.kind", adm.kind, kinds)
    _choice("admittance.direction", adm.direction, directions)
    _vector("admittance.axis", adm.axis, 2)
    require(math.hypot(*adm.axis) > 1e-9, "admittance.axis", "must be a non-zero vector",
             adm.axis)
    check_admittance_law(adm)
    check_stiffness_estimator(adm.estimator)


def check_admittance_law(adm: AdmittanceConfig) -> None:
    """The law's numbers (4.26, 4.35): F_d, m, b, k_d, k^_e and the gamma bounds."""
    require(math.isfinite(adm.desired_force), "admittance.desired_force",
             "must be a finite number", adm.desired_force)
    _positive("admittance.mass", adm.mass)
    if adm.damping is not None:
        _positive("admittance.damping", adm.damping)
    _positive("admittance.damping_ratio", adm.damping_ratio)
    if adm.delay_phase_margin is not None:
        require(0.0 < adm.delay_phase_margin < 90.0, "admittance.delay_phase_margin",
                 "must be in (0, 90) deg or null", adm.delay_phase_margin)
    _positive("admittance.stiffness", adm.stiffness, allow_zero=True)
    if adm.kind == "zero_stiffness":
        require(adm.stiffness == 0.0, "admittance.stiffness",
                 "must be 0 for admittance.kind zero_stiffness", adm.stiffness)
    if adm.assumed_stiffness is not None:
        _positive("admittance.assumed_stiffness", adm.assumed_stiffness)
        require(adm.assumed_stiffness <= MAX_STIFFNESS_N_PER_M,
                 "admittance.assumed_stiffness", f"must be <= {MAX_STIFFNESS_N_PER_M:g} N/m",
                 adm.assumed_stiffness)
    _vector("admittance.gamma_bounds", adm.gamma_bounds, 2)
    require(adm.gamma_bounds[0] <= 0.0 <= adm.gamma_bounds[1], "admittance.gamma_bounds",
             "must be [lower, upper] with lower <= 0 <= upper", adm.gamma_bounds)


def check_simulation(sim: SimulationConfig) -> None:
    if sim.duration is not None:
        _positive("simulation.duration", sim.duration)
        require(sim.duration <= MAX_DURATION_S, "simulation.duration",
                 f"must be in (0, {MAX_DURATION_S:g}] s", sim.duration)
    dt, si, pc = sim.plant.time_step, sim.simulator, sim.plant
    require(dt == 0.0 or dt >= MIN_INTEGRATOR_STEP_S, "simulation.plant.time_step",
             f"must be 0 (continuous) or >= {MIN_INTEGRATOR_STEP_S:g} s", dt)
    _choice("simulation.simulator.integration_scheme", si.integration_scheme, INTEGRATORS)
    _in_range("simulation.simulator.accuracy", si.accuracy, MIN_ACCURACY, 0.1)
    require(si.max_step_size >= MIN_INTEGRATOR_STEP_S, "simulation.simulator.max_step_size",
             f"must be >= {MIN_INTEGRATOR_STEP_S:g} s", si.max_step_size)
    require(si.start_time == 0.0, "simulation.simulator.start_time",
             "must be 0 s (a run starts at t = 0)", si.start_time)
    require(si.target_realtime_rate == 0.0 or 0.1 <= si.target_realtime_rate <= 1e6,
             "simulation.simulator.target_realtime_rate",
             "must be 0 (as fast as it goes) or in [0.1, 1e6]", si.target_realtime_rate)
    _positive("simulation.plant.penetration_allowance", pc.penetration_allowance)
    _positive("simulation.plant.stiction_tolerance", pc.stiction_tolerance)
    _positive("simulation.plant.sap_near_rigid_threshold", pc.sap_near_rigid_threshold,
              allow_zero=True)
    for key, choices in PLANT_CHOICES.items():
        _choice(f"simulation.plant.{key}", getattr(pc, key), choices)


def check_fault(fault: FaultConfig, key: str, size: int = 2) -> None:
    """One fault; ``size``: the force's components (a force_spike's value)."""
    _choice(f"{key}.kind", fault.kind, FAULT_KINDS)
    _positive(f"{key}.start", fault.start, allow_zero=True)
    _positive(f"{key}.duration", fault.duration)
    if fault.kind == "force_spike" or size == 2:
        _vector(f"{key}.value", fault.value, size)
    require(all(math.isfinite(v) and abs(v) <= 1e3 for v in fault.value), f"{key}.value",
             f"must be {size} finite numbers of at most 1000 N", fault.value)


@dataclass(frozen=True)
class ArmRules:
    """What a scenario's sections may hold on one arm (the sections are the same)."""

    controller: ControllerShape
    """The controller section's sizes and choices."""
    contact_laws: tuple[str, ...]
    """environment.kind's values."""
    admittance_kinds: tuple[str, ...]
    """admittance.kind's values."""
    directions: tuple[str, ...]
    """admittance.direction's values: the planar arm's d(theta) (4.5, 4.6) or a fixed axis;
    an axis of the seven-joint path's frame (paths.py)."""


#: arm -> its rules (the scenario's ``arm``).
ARM_RULES = {
    PLANAR_ARM: ArmRules(PLANAR_CONTROLLER,
                         ("none", "spring", "hunt_crossley", "ball", "drake_point"),
                         ("none", "nominal", "zero_stiffness", "adaptive"),
                         ("normal", "tangential", "axis")),
    LWR7_ARM: ArmRules(LWR7_CONTROLLER, ("none", "spring", "hunt_crossley"),
                       ("none", "nominal", "zero_stiffness"),
                       ("normal", "tangential", "binormal")),
}


def check_scenario(s: Scenario) -> None:
    """Check every value and the cross-key rules of a scenario of either arm (ARM_RULES);
    raise ConfigError on the first bad key."""
    _check_finite(s, "")
    _choice("arm", s.arm, tuple(ARM_JOINTS))
    rules, n = ARM_RULES[s.arm], len(s.active_joints)
    check_randomization(s, n)
    require(s.path.theta_max > s.path.theta_min, "path.theta_max",
            "must exceed path.theta_min", s.path.theta_max)
    if s.arm == PLANAR_ARM:
        check_path(s.path)
        require(s.surface.kind == "none", "surface.kind", "must be none on the planar arm "
                "(it presses on the path-shaped wall of environment)", s.surface.kind)
        default = ControllerConfig.limit_fraction
        require(s.controller.limit_fraction == default, "controller.limit_fraction",
                f"must be {default} on the planar arm (the seven-joint arm's fraction of the "
                "URDF's limits; the planar bounds are controller.q_bound, v_bound, u_bound)",
                s.controller.limit_fraction)
    else:
        check_space_path(s.path, s.surface)
    check_environment(s.environment, rules.contact_laws)
    check_robot(s.robot, n)
    check_force_sensor(s.force_sensor)
    check_velocity_estimator(s.velocity_estimator)
    check_controller(s.controller, rules.controller)
    check_admittance(s.admittance, rules.admittance_kinds, rules.directions)
    check_simulation(s.simulation)
    for i, fault in enumerate(s.faults):
        check_fault(fault, f"faults[{i}]", size=rules.controller.task_dim)
    check_controller_run(s)
    c = s.controller
    if c.kind == "feedback_linearization":
        require(s.admittance.direction != "tangential", "admittance.direction",
                 "must be normal or axis for controller.kind feedback_linearization (it "
                 "controls the force through the transversal coordinate, Sec. 4.1)",
                 s.admittance.direction)
    if s.environment.kind == "drake_point":
        require(s.path.kind == "line", "environment.kind",
                 "drake_point needs path.kind line (a flat wall)", s.environment.kind)
    if s.arm != PLANAR_ARM:
        _check_space_task(s)
    _scenario_run_bounds(s)


def _check_space_task(s: Scenario) -> None:
    """The seven-joint arm's cross-key rules: contact and force only on a surface, its
    start at rest at path.theta_min."""
    c, a = s.controller, s.admittance
    if s.surface.kind == "none":
        require(s.environment.kind == "none", "environment.kind",
                "must be none in free space (surface.kind none)", s.environment.kind)
        require(a.kind == "none", "admittance.kind",
                "must be none in free space (surface.kind none: no force to control)", a.kind)
    else:
        require(s.environment.kind != "none", "environment.kind", "must be spring or "
                "hunt_crossley on a surface (surface.kind ball | table)", s.environment.kind)
    if a.kind != "none":
        require(a.desired_force > 0.0, "admittance.desired_force",
                "must be > 0 N (a pressing force)", a.desired_force)
    require(0.0 < c.limit_fraction <= 1.0, "controller.limit_fraction", "must be in (0, 1]",
            c.limit_fraction)
    require(c.theta_initial is None, "controller.theta_initial", "must be null on this arm "
            "(the run starts at rest at path.theta_min)", c.theta_initial)


def check_sensing(s) -> None:
    """The cross-key rules of the force_sensor and velocity_estimator sections against the
    run (``s.duration_s``, ``s.controller.period``) and the contact (``s.environment``,
    ``s.admittance``) of either arm."""
    period, duration = s.controller.period, s.duration_s
    d = s.force_sensor.delay_steps
    require(d * period < duration, "force_sensor.delay_steps",
             f"the delay must be shorter than the run ({duration:g} s = "
             f"{duration / period:.0f} periods)", d)
    if s.environment.kind != "none" and s.admittance.kind != "none":
        limit = max(abs(s.admittance.desired_force), MIN_NOISE_LIMIT_N)
        require(s.force_sensor.noise_std <= limit, "force_sensor.noise_std",
                 f"must be <= max(admittance.desired_force, {MIN_NOISE_LIMIT_N:g} N) = "
                 f"{limit:g} N (beyond, the held force of Remark 5.1 is noise)",
                 s.force_sensor.noise_std)
    ve = s.velocity_estimator
    if ve.enabled:
        require(ve.cutoff_frequency >= MIN_VELOCITY_CUTOFF_HZ,
                 "velocity_estimator.cutoff_frequency",
                 f"must be >= {MIN_VELOCITY_CUTOFF_HZ:g} Hz (a slower low-pass lags the "
                 "NMPC's velocity into instability: measured at 20 Hz on circle_force)",
                 ve.cutoff_frequency)


def _scenario_run_bounds(s: Scenario) -> None:
    """Cross-key rules that keep the run bounded and its start inside the bounds."""
    c, sim = s.controller, s.simulation
    nyquist = 0.5 / c.period
    require(s.environment.stiffness_frequency <= nyquist,
             "environment.stiffness_frequency",
             f"must be <= {nyquist:g} Hz (half the controller's sampling rate)",
             s.environment.stiffness_frequency)
    env, dt = s.environment, sim.plant.time_step
    if dt > 0.0 and env.kind in ("spring", "hunt_crossley", "ball"):
        table = env.stiffness_table if env.kind == "ball" else []
        k_max = max([env.stiffness + env.stiffness_amplitude, *table])
        dt_max = math.sqrt(DISCRETE_CONTACT_MASS_KG / k_max)
        require(dt <= dt_max, "simulation.plant.time_step",
                 f"must be <= {dt_max:.3g} s against a {k_max:g} N/m environment "
                 "(explicit contact force: stability), or 0 (continuous)", dt)
    if s.robot.initial_q and c.q_bound:
        require(all(abs(q) <= b for q, b in zip(s.robot.initial_q, c.q_bound,
                                                  strict=True)),
                 "robot.initial_q", f"must lie within controller.q_bound {c.q_bound}",
                 s.robot.initial_q)
    check_sensing(s)
    if s.environment.kind != "none":
        # A pressing force: the tool pushes on the material; 0 N follows the surface
        # (Fig. 5.18), a pull cannot be exerted by a contact.
        require(s.admittance.desired_force >= 0.0, "admittance.desired_force",
                 "must be >= 0 (a pressing force) with an environment",
                 s.admittance.desired_force)
