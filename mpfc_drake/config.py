"""Scenario schema: dataclasses loaded from YAML with Drake's ``yaml_load_typed``.

A scenario names the path, the environment, the sensors, the controller and the
admittance. Every number of SPEC has a key here, with its unit in the docstring.
Loading is: the YAML file first, then ``--set dotted.key=value`` overrides (values
parsed as YAML), then a check of every value. Bad input raises :class:`ConfigError`
with one line naming the key and what is allowed, before anything is simulated.
"""


import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from mpfc_drake import DIAGRAMS_DIR

TWO_PI = 2.0 * math.pi


class ConfigError(ValueError):
    """A scenario key has a value that is not allowed (one line: key and what is allowed)."""


def _require(ok: bool, key: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ConfigError(f"{key}: {allowed}, got {value!r}")


def _choice(key: str, value: str, choices: tuple[str, ...]) -> None:
    _require(value in choices, key, "must be one of " + " | ".join(choices), value)


def _positive(key: str, value: float, allow_zero: bool = False) -> None:
    ok = value >= 0.0 if allow_zero else value > 0.0
    _require(ok and math.isfinite(value), key, ">= 0" if allow_zero else "must be > 0", value)


def _vector(key: str, value: list, n: int) -> None:
    _require(len(value) == n, key, f"must be a list of {n} numbers", value)


@dataclass
class PathConfig:
    """The geometric path p(theta) in the arm's plane (SPEC section 3), coordinates [m]
    measured from joint 2's axis: y1 horizontal, y2 vertical (up)."""

    kind: str = "circle"
    """circle | sine | line | spline."""
    center: list[float] = field(default_factory=lambda: [0.4, 0.55])
    """Circle center (y1c, y2c) [m]."""
    radius: float = 0.1
    """Circle radius r_c [m]."""
    amplitude: float = 0.01
    """Sine amplitude a [m] (5.5a)."""
    start: list[float] = field(default_factory=lambda: [0.45, 0.4])
    """Sine / line start point y0 [m]."""
    end: list[float] = field(default_factory=lambda: [0.45, 0.55])
    """Sine / line end point yf [m]."""
    points: list[list[float]] = field(default_factory=list)
    """Spline through-points [[y1, y2], ...] [m] (at least 3)."""
    theta_min: float = -TWO_PI
    """Lower end of the path parameter theta_0 [1]."""
    theta_max: float = 0.0
    """Upper end of the path parameter theta_f [1]."""

    def validate(self) -> None:
        _choice("path.kind", self.kind, ("circle", "sine", "line", "spline"))
        _vector("path.center", self.center, 2)
        _vector("path.start", self.start, 2)
        _vector("path.end", self.end, 2)
        _positive("path.radius", self.radius)
        _positive("path.amplitude", self.amplitude, allow_zero=True)
        _require(self.theta_max > self.theta_min, "path.theta_max", "must exceed path.theta_min",
                 self.theta_max)
        if self.kind == "spline":
            _require(len(self.points) >= 3 and all(len(p) == 2 for p in self.points),
                     "path.points", "must be a list of at least 3 [y1, y2] points", self.points)
        if self.kind == "line":
            _require(self.start != self.end, "path.end", "must differ from path.start", self.end)


@dataclass
class EnvironmentConfig:
    """The compliant surface the tool presses on (Ch. 3.4). Its surface coincides with the
    path (shifted by ``surface_offset`` along the material side); the material lies on the
    side ``side * n(theta)`` of the path."""

    kind: str = "none"
    """none | spring (Kelvin-Voigt 3.9) | hunt_crossley (3.24) | ball (Sec. 5.2.2) |
    drake_point (Drake's own point contact on a box, cross-check; line paths only)."""
    stiffness: float = 5e3
    """Stiffness k_e [N/m] (spring, hunt_crossley alpha1, ball at zero depth)."""
    damping: float = 0.0
    """Kelvin-Voigt damping [N s/m] (spring); Hunt-Crossley alpha2 [s/m] (hunt_crossley)."""
    hunt_crossley_exponent: float = 1.0
    """Exponent n of (3.24) [1]; with n=1 alpha1 is a stiffness in N/m."""
    friction: float = 0.0
    """Coulomb friction coefficient mu (3.10) [1]."""
    friction_smoothing_velocity: float = 1e-3
    """Velocity [m/s] of the tanh that smooths sgn(v_t) in (3.10)."""
    side: float = 1.0
    """+1: material on the +n side of the path (the circle: the wall of a disk-shaped hole,
    pressed outward); -1: on the -n side."""
    surface_offset: float = 0.0
    """Surface position beyond the path along the material side [m]."""
    stiffness_amplitude: float = 0.0
    """Time-varying stiffness k(t) = stiffness + amplitude sin(2 pi f t) [N/m] (Fig. 5.9)."""
    stiffness_frequency: float = 0.0
    """Frequency f of the stiffness variation [Hz]."""
    depth_table: list[float] = field(default_factory=lambda: [0.002, 0.004, 0.006, 0.008,
                                                              0.010, 0.015])
    """Ball: penetration depths [m] at which the stiffness is tabulated (Sec. 5.2.2)."""
    stiffness_table: list[float] = field(default_factory=lambda: [700.0, 800.0, 950.0, 1150.0,
                                                                  1400.0, 2200.0])
    """Ball: stiffness [N/m] at those depths (rises with depth: air pressure)."""
    radius_variation: float = 0.0
    """Ball: amplitude [m] of the surface-radius inhomogeneity r(theta) = r + a sin(k theta)."""
    radius_variation_lobes: float = 3.0
    """Ball: number k of lobes of the inhomogeneity per 2 pi of theta."""
    stiffness_schedule: list[list[float]] = field(default_factory=list)
    """Piecewise-constant stiffness [[t0, k0], [t1, k1], ...] (time [s], stiffness [N/m]):
    from t_i on the environment's stiffness is k_i (before t0: ``stiffness``); it replaces
    ``stiffness`` as the scale of the ball's table and of the sinusoidal variation."""

    def validate(self) -> None:
        _choice("environment.kind", self.kind,
                ("none", "spring", "hunt_crossley", "ball", "drake_point"))
        _positive("environment.stiffness", self.stiffness)
        _positive("environment.damping", self.damping, allow_zero=True)
        _positive("environment.hunt_crossley_exponent", self.hunt_crossley_exponent)
        _positive("environment.friction", self.friction, allow_zero=True)
        _positive("environment.friction_smoothing_velocity", self.friction_smoothing_velocity)
        _require(self.side in (1.0, -1.0), "environment.side", "must be 1 or -1", self.side)
        _require(0.0 <= self.stiffness_amplitude < self.stiffness,
                 "environment.stiffness_amplitude", "must be in [0, environment.stiffness)",
                 self.stiffness_amplitude)
        _positive("environment.stiffness_frequency", self.stiffness_frequency, allow_zero=True)
        _require(len(self.depth_table) == len(self.stiffness_table) >= 1,
                 "environment.stiffness_table", "must have one entry per depth_table entry",
                 self.stiffness_table)
        depths = self.depth_table
        _require(all(b > a for a, b in zip(depths[:-1], depths[1:], strict=True))
                 and depths[0] > 0, "environment.depth_table",
                 "must be positive and strictly increasing", self.depth_table)
        _require(all(k > 0 for k in self.stiffness_table), "environment.stiffness_table",
                 "must be positive", self.stiffness_table)
        _positive("environment.radius_variation", self.radius_variation, allow_zero=True)
        self._validate_schedule()

    def _validate_schedule(self) -> None:
        key, sched = "environment.stiffness_schedule", self.stiffness_schedule
        if not sched:
            return
        _require(self.kind in ("spring", "hunt_crossley", "ball"), key,
                 "needs environment.kind spring | hunt_crossley | ball", self.kind)
        _require(all(len(e) == 2 for e in sched), key, "must be a list of [time_s, stiffness] "
                 "pairs", sched)
        times, ks = [e[0] for e in sched], [e[1] for e in sched]
        _require(all(math.isfinite(t) for t in times) and times[0] >= 0.0
                 and all(b > a for a, b in zip(times[:-1], times[1:], strict=True)), key,
                 "times must be finite, >= 0 and strictly increasing", sched)
        _require(all(math.isfinite(k) and k > 0.0 for k in ks), key,
                 "stiffnesses must be finite and > 0", sched)
        _require(self.stiffness_amplitude < min(ks), "environment.stiffness_amplitude",
                 "must be below every stiffness of environment.stiffness_schedule",
                 self.stiffness_amplitude)


@dataclass
class RobotConfig:
    """The KUKA LWR IV in its planar configuration (joints 2 and 4)."""

    tool_length: float = 0.0
    """Tool (pen) length beyond the flange along link 7's z axis [m]."""
    friction_viscous: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Viscous joint friction of the plant [N m s/rad] (joints 2, 4)."""
    friction_coulomb: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Coulomb joint friction of the plant [N m] (joints 2, 4), smoothed by tanh."""
    friction_smoothing_velocity: float = 0.01
    """Velocity [rad/s] of the tanh that smooths the Coulomb friction."""
    model_friction_scale: float = 1.0
    """Controller's friction model = plant's times this (1: exact; 0: friction unmodelled)."""
    initial_q: list[float] = field(default_factory=list)
    """Initial joint positions (q2, q4) [rad]; empty: inverse kinematics to the path start."""
    elbow: float = 1.0
    """Sign of q4 chosen by the inverse kinematics when initial_q is empty (+1 or -1)."""

    def validate(self) -> None:
        _positive("robot.tool_length", self.tool_length, allow_zero=True)
        _vector("robot.friction_viscous", self.friction_viscous, 2)
        _vector("robot.friction_coulomb", self.friction_coulomb, 2)
        for i in range(2):
            _positive(f"robot.friction_viscous[{i}]", self.friction_viscous[i], allow_zero=True)
            _positive(f"robot.friction_coulomb[{i}]", self.friction_coulomb[i], allow_zero=True)
        _positive("robot.friction_smoothing_velocity", self.friction_smoothing_velocity)
        _positive("robot.model_friction_scale", self.model_friction_scale, allow_zero=True)
        _require(len(self.initial_q) in (0, 2), "robot.initial_q",
                 "must be empty or a list of 2 numbers", self.initial_q)
        _require(self.elbow in (1.0, -1.0), "robot.elbow", "must be 1 or -1", self.elbow)


@dataclass
class ForceSensorConfig:
    """Force sensor: sample-and-hold at the controller period, delay, Gaussian noise."""

    delay_steps: int = 0
    """Measurement delay d, a whole number of controller periods."""
    noise_std: float = 0.0
    """Standard deviation of the additive Gaussian noise per axis [N]."""
    seed: int = 0
    """Seed of the noise generator."""

    def validate(self) -> None:
        _require(self.delay_steps >= 0, "force_sensor.delay_steps",
                 "must be a whole number of samples >= 0", self.delay_steps)
        _positive("force_sensor.noise_std", self.noise_std, allow_zero=True)


@dataclass
class VelocityEstimatorConfig:
    """Joint-velocity estimate: difference quotient of sampled q plus a first-order low-pass
    (Sec. 5.2.1)."""

    enabled: bool = False
    """False: the controller receives the true joint velocity (nominal simulations)."""
    cutoff_frequency: float = 100.0
    """Low-pass cut-off [Hz]."""

    def validate(self) -> None:
        _positive("velocity_estimator.cutoff_frequency", self.cutoff_frequency)


@dataclass
class ControllerConfig:
    """The controller block: the NMPC (2.26 / 4.41) or the impedance baseline (3.12, 3.16)."""

    kind: str = "nmpc"
    """nmpc | impedance."""
    solver: str = "snopt"
    """NMPC solver: snopt | ipopt | rti (real-time iteration)."""
    period: float = 0.003
    """Sampling period delta [s]."""
    horizon_steps: int = 10
    """Number N of shooting intervals; the horizon is N * period [s]."""
    weights_w: list[float] = field(default_factory=lambda: [5e8, 5e8, 10.0])
    """W = diag(w1, w2, w3) on (e1, e2, theta - theta_f) (5.4)."""
    weights_r: list[float] = field(default_factory=lambda: [0.5, 0.5, 1e-4])
    """R = diag(r1, r2, r3) on (u2, u4, v) (5.4)."""
    q_bound: list[float] = field(default_factory=lambda: [2.09, 2.09])
    """|q2|, |q4| bound [rad]."""
    v_bound: list[float] = field(default_factory=lambda: [0.5, 0.5])
    """|q2'|, |q4'| bound [rad/s]."""
    u_bound: list[float] = field(default_factory=lambda: [6.0, 3.0])
    """|u2|, |u4| torque bound [N m] (torque without the gravity term)."""
    theta_dot_bounds: list[float] = field(default_factory=lambda: [0.0, 0.4])
    """Path speed bounds [1/s]."""
    theta_ddot_bounds: list[float] = field(default_factory=lambda: [-10.0, 10.0])
    """Timing-law input v = theta'' bounds [1/s^2]."""
    theta_final: float | None = None
    """theta_f of the cost [1]; None: path.theta_max."""
    theta_initial: float | None = None
    """Initial theta [1]; None: the nearest point (2.28)."""
    qp_solver: str = "clarabel"
    """QP solver of the real-time iteration: clarabel | osqp (both ship with Drake)."""
    integrator_substeps: int = 1
    """RK4 steps per shooting interval in the OCP's prediction."""
    max_iterations: int = 300
    """Iteration limit of SNOPT / IPOPT per update (a cold start gets 10x). Warm samples
    take a few; the start from rest on a sine of amplitude 0.02 took SNOPT over 100."""
    delay_compensation: bool = False
    """Forward-simulate the model over the force-sensor delay (Sec. 2.3.2)."""
    impedance_stiffness: float = 2000.0
    """Impedance baseline: K_d [N/m] (3.16)."""
    impedance_damping_ratio: float = 1.0
    """Impedance baseline: damping ratio of M_d, K_d (B_d = 2 zeta sqrt(K_d M_d))."""
    impedance_mass: float = 1.0
    """Impedance baseline: M_d [kg] (3.16)."""
    impedance_force_gain: float = 1.0
    """Impedance baseline: integral gain on the force error [m/(N s)] that moves the
    reference into the surface until the desired force is reached."""
    path_speed: float = 0.2
    """Impedance baseline: constant theta' [1/s] of its reference along the path."""

    def validate(self) -> None:
        _choice("controller.kind", self.kind, ("nmpc", "impedance"))
        _choice("controller.solver", self.solver, ("snopt", "ipopt", "rti"))
        _choice("controller.qp_solver", self.qp_solver, ("clarabel", "osqp"))
        _positive("controller.period", self.period)
        _require(self.horizon_steps >= 1, "controller.horizon_steps", "must be >= 1",
                 self.horizon_steps)
        for key, n in (("weights_w", 3), ("weights_r", 3), ("q_bound", 2), ("v_bound", 2),
                       ("u_bound", 2), ("theta_dot_bounds", 2), ("theta_ddot_bounds", 2)):
            _vector(f"controller.{key}", getattr(self, key), n)
        for key in ("weights_w", "weights_r", "q_bound", "v_bound", "u_bound"):
            for i, x in enumerate(getattr(self, key)):
                _positive(f"controller.{key}[{i}]", x)
        for key in ("theta_dot_bounds", "theta_ddot_bounds"):
            lo, hi = getattr(self, key)
            _require(lo <= hi, f"controller.{key}", "must be [lower, upper] with lower <= upper",
                     [lo, hi])
        _require(self.integrator_substeps >= 1, "controller.integrator_substeps", "must be >= 1",
                 self.integrator_substeps)
        _require(self.max_iterations >= 1, "controller.max_iterations", "must be >= 1",
                 self.max_iterations)
        _positive("controller.impedance_stiffness", self.impedance_stiffness)
        _positive("controller.impedance_damping_ratio", self.impedance_damping_ratio)
        _positive("controller.impedance_mass", self.impedance_mass)
        _positive("controller.impedance_force_gain", self.impedance_force_gain, allow_zero=True)
        _positive("controller.path_speed", self.path_speed, allow_zero=True)


@dataclass
class StiffnessEstimatorConfig:
    """Online estimate of the environment stiffness k_e and surface position s along the force
    direction (admittance.kind adaptive; Sec. 7.1's future work): an extended Kalman filter
    on f = k_e (x - s), x the tool's offset from the path along d(theta) (4.39), with
    random-walk parameters and a covariance reset when the innovations show a change."""

    stiffness_rate: float = 0.05
    """Random-walk drift of k_e relative to k_e [1/sqrt(s)]."""
    surface_rate: float = 1e-4
    """Random-walk drift of s [m/sqrt(s)]."""
    initial_stiffness_std: float = 1.0
    """Initial (and after a reset) standard deviation of k_e relative to the estimate [1];
    the initial estimate is the assumed stiffness k^_e."""
    initial_surface_std: float = 1e-3
    """Initial standard deviation of s [m]; the initial estimate is s = 0 (the path)."""
    force_std: float | None = None
    """Force-measurement standard deviation the filter assumes [N]; None: force_sensor.noise_std
    (at least 0.05 N)."""
    min_force: float = 0.5
    """Samples with an exerted force below this [N] are not used (no contact)."""
    change_window: float = 0.03
    """Time constant [s] of the innovations' moving average that detects a change."""
    change_threshold: float = 5.0
    """Reset the stiffness covariance when that average exceeds this many of its standard
    deviations [1]."""

    def validate(self) -> None:
        p = "admittance.estimator."
        _positive(p + "stiffness_rate", self.stiffness_rate, allow_zero=True)
        _positive(p + "surface_rate", self.surface_rate, allow_zero=True)
        _positive(p + "initial_stiffness_std", self.initial_stiffness_std)
        _positive(p + "initial_surface_std", self.initial_surface_std)
        if self.force_std is not None:
            _positive(p + "force_std", self.force_std)
        _positive(p + "min_force", self.min_force, allow_zero=True)
        _positive(p + "change_window", self.change_window)
        _positive(p + "change_threshold", self.change_threshold)


@dataclass
class AdmittanceConfig:
    """The desired admittance, a virtual state (gamma, gamma') of the OCP (Sec. 4.2.1)."""

    kind: str = "none"
    """none | nominal (4.26, 4.30) | zero_stiffness (4.35, 4.37) | adaptive (nominal with
    gamma_d = s^ + F_d / k^_e from the online estimator, ``estimator``)."""
    desired_force: float = 10.0
    """Desired force F_d along the direction [N]."""
    direction: str = "normal"
    """normal (4.6) | tangential (4.5) | axis (a fixed unit vector, ``axis``)."""
    axis: list[float] = field(default_factory=lambda: [1.0, 0.0])
    """Fixed direction for direction = axis (normalized on use)."""
    mass: float = 1.0
    """Admittance mass m [kg]."""
    damping: float | None = None
    """Admittance damping b [N s/m]; None: b = 2 zeta sqrt(k m) with k the assumed stiffness."""
    damping_ratio: float = 3.25
    """zeta of the damping rule (Table C.2: 2 zeta = 6.5)."""
    stiffness: float = 0.0
    """Admittance stiffness k_d [N/m] (nominal only; zero for zero_stiffness)."""
    assumed_stiffness: float | None = None
    """Environment stiffness k^_e the controller assumes [N/m]; None: environment.stiffness."""
    gamma_bounds: list[float] = field(default_factory=lambda: [-0.05, 0.05])
    """Bounds on the path offset gamma [m]."""
    estimator: StiffnessEstimatorConfig = field(default_factory=StiffnessEstimatorConfig)
    """The stiffness estimator of admittance.kind adaptive."""

    def validate(self) -> None:
        _choice("admittance.kind", self.kind, ("none", "nominal", "zero_stiffness", "adaptive"))
        _choice("admittance.direction", self.direction, ("normal", "tangential", "axis"))
        _vector("admittance.axis", self.axis, 2)
        _require(math.hypot(*self.axis) > 1e-9, "admittance.axis", "must be a non-zero vector",
                 self.axis)
        _require(math.isfinite(self.desired_force), "admittance.desired_force",
                 "must be a finite number", self.desired_force)
        _positive("admittance.mass", self.mass)
        if self.damping is not None:
            _positive("admittance.damping", self.damping)
        _positive("admittance.damping_ratio", self.damping_ratio)
        _positive("admittance.stiffness", self.stiffness, allow_zero=True)
        if self.kind == "zero_stiffness":
            _require(self.stiffness == 0.0, "admittance.stiffness",
                     "must be 0 for admittance.kind zero_stiffness", self.stiffness)
        if self.assumed_stiffness is not None:
            _positive("admittance.assumed_stiffness", self.assumed_stiffness)
        _vector("admittance.gamma_bounds", self.gamma_bounds, 2)
        _require(self.gamma_bounds[0] <= 0.0 <= self.gamma_bounds[1], "admittance.gamma_bounds",
                 "must be [lower, upper] with lower <= 0 <= upper", self.gamma_bounds)
        self.estimator.validate()


@dataclass
class SimulationConfig:
    """Simulator settings."""

    duration: float = 3.0
    """Simulated time [s]."""
    plant_time_step: float = 0.0
    """MultibodyPlant time step [s]; 0: continuous plant with an error-controlled integrator."""
    integrator: str = "runge_kutta3"
    """Drake integrator of the continuous plant (runge_kutta3 | runge_kutta5 | ...)."""
    accuracy: float = 1e-6
    """Integrator target accuracy (continuous plant)."""
    max_step: float = 1e-3
    """Largest integrator step [s]."""

    def validate(self) -> None:
        _positive("simulation.duration", self.duration)
        _positive("simulation.plant_time_step", self.plant_time_step, allow_zero=True)
        _choice("simulation.integrator", self.integrator,
                ("runge_kutta2", "runge_kutta3", "runge_kutta5", "implicit_euler", "radau3"))
        _positive("simulation.accuracy", self.accuracy)
        _positive("simulation.max_step", self.max_step)


@dataclass
class Scenario:
    """One simulated study: path, environment, robot, sensors, controller and admittance."""

    name: str = "unnamed"
    description: str = ""
    path: PathConfig = field(default_factory=PathConfig)
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    force_sensor: ForceSensorConfig = field(default_factory=ForceSensorConfig)
    velocity_estimator: VelocityEstimatorConfig = field(default_factory=VelocityEstimatorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    admittance: AdmittanceConfig = field(default_factory=AdmittanceConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def validate(self) -> None:
        """Check every value and the cross-key rules; raise ConfigError on the first bad key."""
        for f in dataclasses.fields(self):
            section = getattr(self, f.name)
            if hasattr(section, "validate"):
                section.validate()
        c = self.controller
        _require(c.period * c.horizon_steps <= 1.0, "controller.horizon_steps",
                 "horizon_steps * period must be <= 1 s", c.horizon_steps)
        _require(self.simulation.plant_time_step <= c.period, "simulation.plant_time_step",
                 f"must be <= controller.period ({c.period})", self.simulation.plant_time_step)
        if c.theta_initial is not None:
            _require(self.path.theta_min <= c.theta_initial <= self.path.theta_max,
                     "controller.theta_initial", "must lie in [path.theta_min, path.theta_max]",
                     c.theta_initial)
        if self.environment.kind == "drake_point":
            _require(self.path.kind == "line", "environment.kind",
                     "drake_point needs path.kind line (a flat wall)", self.environment.kind)

    @property
    def assumed_stiffness(self) -> float:
        """k^_e used by the controller [N/m] (one source: admittance or environment)."""
        a = self.admittance.assumed_stiffness
        return self.environment.stiffness if a is None else a


# ----------------------------------------------------------------------------- loading


def _allowed_keys(schema: type) -> dict[str, Any]:
    hints = typing.get_type_hints(schema)
    return {f.name: hints[f.name] for f in dataclasses.fields(schema)}


def _check_keys(data: Any, schema: type, prefix: str) -> None:
    """Reject unknown keys with their full dotted name and the allowed ones."""
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'scenario'}: must be a mapping of keys, got {data!r}")
    allowed = _allowed_keys(schema)
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if key not in allowed:
            raise ConfigError(f"{dotted}: unknown key; allowed: {', '.join(allowed)}")
        if dataclasses.is_dataclass(allowed[key]):
            _check_keys(value, allowed[key], dotted + ".")


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{dotted}: {part} is not a section")
    node[parts[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``dotted.key=value`` (value as YAML, so numbers and lists work)."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as e:
        raise ConfigError(f"{key}: value {raw!r} is not valid YAML ({e.problem})") from None
    return key.strip(), value


def scenario_names() -> list[str]:
    """Names of the scenarios shipped in diagrams/."""
    return sorted(p.stem for p in DIAGRAMS_DIR.glob("*.yaml"))


def resolve_scenario_path(name_or_path: str) -> FsPath:
    p = FsPath(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    candidate = DIAGRAMS_DIR / f"{name_or_path}.yaml"
    if candidate.exists():
        return candidate
    raise ConfigError(f"scenario: unknown scenario {name_or_path!r}; "
                      f"allowed: {', '.join(scenario_names())} or a path to a .yaml file")


def scenario_from_dict(data: dict, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Build a validated Scenario from a mapping plus ``dotted.key=value`` overrides."""
    data = copy.deepcopy(data) if data else {}
    for text in overrides:
        key, value = parse_override(text)
        _set_dotted(data, key, value)
    _check_keys(data, Scenario, "")
    kwargs = {}
    for key, schema in _allowed_keys(Scenario).items():
        if key not in data:
            continue
        if dataclasses.is_dataclass(schema):
            try:
                kwargs[key] = yaml_load_typed(schema=schema, data=yaml.safe_dump(data[key]))
            except (RuntimeError, ValueError, TypeError) as e:
                msg = str(e).splitlines()[0]
                raise ConfigError(f"{key}: {msg}") from None
        else:
            kwargs[key] = str(data[key])
    scenario = Scenario(**kwargs)
    scenario.validate()
    return scenario


def load_scenario(name_or_path: str, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load a scenario by name (diagrams/NAME.yaml) or file path, then apply overrides."""
    path = resolve_scenario_path(name_or_path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise ConfigError(f"{path.name}: not valid YAML ({e})") from None
    data.setdefault("name", path.stem)
    return scenario_from_dict(data, overrides)


def dump_scenario(scenario: Scenario) -> str:
    """The resolved scenario as YAML (every key, defaults included)."""
    return yaml_dump_typed(scenario)
