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
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from mpfc_drake import DIAGRAMS_DIR

TWO_PI = 2.0 * math.pi

# ----------------------------------------------------------------------------- limits
# Generous but finite bounds that keep a run's cost (wall time, memory) finite. Each is far
# beyond the thesis's values (SPEC: delta 3..10 ms, N = 10, durations of a few seconds).

MAX_DURATION_S = 3600.0
"""Longest simulated time [s] (simulation.duration, --duration)."""
MIN_NOISE_LIMIT_N = 2.0
"""With an admittance the force noise std may reach max(F_d, this) [N]: 100 % noise at 2 N
(the campaign's corner) holds the bounds; 100 N at 10 N drove |v| to 4.8 times its bound."""
MIN_VELOCITY_CUTOFF_HZ = 50.0
"""Lowest cut-off of the velocity estimator's low-pass [Hz]: at 20 Hz circle_force's |v|
reached 1.4 times its bound and the force oscillated (2.9 N std); 1 Hz, 7 times."""
MAX_SAMPLES = 1_000_000
"""Most controller periods in a run (duration / period): the log holds one row each."""
MIN_PERIOD_S = 1e-4
"""Shortest controller period [s]."""
MAX_PERIOD_S = 0.1
"""Longest controller period [s]."""
MAX_HORIZON_STEPS = 50
"""Most shooting intervals N (the solve cost grows with N; N = 333 took 9.6 s a step)."""
MAX_INTEGRATOR_SUBSTEPS = 20
"""Most RK4 steps per shooting interval in the OCP's prediction."""
MAX_SOLVER_ITERATIONS = 1000
"""Largest controller.max_iterations (a cold start gets 10x)."""
MIN_INTEGRATOR_STEP_S = 1e-5
"""Smallest simulation.max_step and non-zero simulation.plant_time_step [s]."""
MIN_ACCURACY = 1e-9
"""Tightest integrator target accuracy (simulation.accuracy); the loosest is 0.1."""
MAX_DELAY_STEPS = 1000
"""Longest force-sensor delay [controller periods]; it must also be shorter than the run."""
MAX_STIFFNESS_N_PER_M = 1e8
"""Stiffest environment (stiffness, stiffness_table, assumed stiffness) [N/m]."""
MAX_DAMPING = 1e4
"""Largest environment damping [N s/m] (spring) or Hunt-Crossley alpha2 [s/m]."""
MIN_SMOOTHING_VELOCITY = 1e-5
"""Smallest tanh smoothing velocity of friction [m/s or rad/s] (smaller: a stiff ODE)."""
MAX_ABS_VALUE = 1e12
"""Largest magnitude of any number in a scenario (the largest shipped weight is 5e10)."""
MAX_LIST_LENGTH = 10_000
"""Most entries of any list (spline points, depth / stiffness tables)."""
MAX_NOISE_STD_N = 1e3
"""Largest force-sensor noise standard deviation [N] (the thesis's: 2 N, Fig. 5.12)."""
DISCRETE_CONTACT_MASS_KG = 1.0
"""Smallest effective tool mass [kg] of the stability rule of a discrete plant against a
compliant environment (its force is applied explicitly once per plant step):
plant_time_step * sqrt(k_max / m) <= 1, a margin of 2 on the explicit limit."""
MAX_SEED = 2**32 - 1
"""Largest force_sensor.seed (seeds are 0 .. 2**32 - 1)."""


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


def _in_range(key: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    _require(lo <= value <= hi, key, f"must be in [{lo:g}, {hi:g}]{unit}", value)


def _check_finite(obj: Any, prefix: str) -> None:
    """Every number of a section finite and at most MAX_ABS_VALUE in magnitude; every list
    at most MAX_LIST_LENGTH long (walks nested lists)."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return
    if isinstance(obj, int | float):
        _require(math.isfinite(obj) and abs(obj) <= MAX_ABS_VALUE, prefix,
                 f"must be a finite number of magnitude <= {MAX_ABS_VALUE:g}", obj)
    elif isinstance(obj, list):
        _require(len(obj) <= MAX_LIST_LENGTH, prefix, f"must have at most {MAX_LIST_LENGTH} "
                 "entries", f"{len(obj)} entries")
        for i, x in enumerate(obj):
            _check_finite(x, f"{prefix}[{i}]")
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            _check_finite(getattr(obj, f.name), f"{prefix}.{f.name}" if prefix else f.name)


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
    laps: int = 1
    """How many times a closed path (a circle over 2 pi) is followed: the parameter runs over
    [theta_max - laps (theta_max - theta_min), theta_max]."""

    def parameter_range(self) -> tuple[float, float]:
        """(theta_0, theta_f) of the followed path, laps included [1]."""
        return self.theta_max - self.laps * (self.theta_max - self.theta_min), self.theta_max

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
        _require(1 <= self.laps <= 100, "path.laps", "must be a whole number in [1, 100]",
                 self.laps)
        closed = self.kind == "circle" and abs(self.theta_max - self.theta_min - TWO_PI) < 1e-9
        _require(self.laps == 1 or closed, "path.laps",
                 "may exceed 1 only on a closed path (a circle with theta_max - theta_min = 2 pi)",
                 self.laps)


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
        _require(self.stiffness <= MAX_STIFFNESS_N_PER_M, "environment.stiffness",
                 f"must be <= {MAX_STIFFNESS_N_PER_M:g} N/m", self.stiffness)
        _positive("environment.damping", self.damping, allow_zero=True)
        _require(self.damping <= MAX_DAMPING, "environment.damping",
                 f"must be <= {MAX_DAMPING:g}", self.damping)
        _positive("environment.hunt_crossley_exponent", self.hunt_crossley_exponent)
        _in_range("environment.hunt_crossley_exponent", self.hunt_crossley_exponent, 0.1, 10.0)
        _positive("environment.friction", self.friction, allow_zero=True)
        _in_range("environment.friction", self.friction, 0.0, 10.0)
        _require(self.friction_smoothing_velocity >= MIN_SMOOTHING_VELOCITY,
                 "environment.friction_smoothing_velocity",
                 f"must be >= {MIN_SMOOTHING_VELOCITY:g} m/s", self.friction_smoothing_velocity)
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
        _require(all(0 < k <= MAX_STIFFNESS_N_PER_M for k in self.stiffness_table),
                 "environment.stiffness_table", f"must be in (0, {MAX_STIFFNESS_N_PER_M:g}] N/m",
                 self.stiffness_table)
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
        _require(self.friction_smoothing_velocity >= MIN_SMOOTHING_VELOCITY,
                 "robot.friction_smoothing_velocity",
                 f"must be >= {MIN_SMOOTHING_VELOCITY:g} rad/s", self.friction_smoothing_velocity)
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
        _require(0 <= self.delay_steps <= MAX_DELAY_STEPS, "force_sensor.delay_steps",
                 f"must be a whole number of samples in [0, {MAX_DELAY_STEPS}]", self.delay_steps)
        _require(0 <= self.seed <= MAX_SEED, "force_sensor.seed", f"must be in [0, {MAX_SEED}]",
                 self.seed)
        _positive("force_sensor.noise_std", self.noise_std, allow_zero=True)
        _require(self.noise_std <= MAX_NOISE_STD_N, "force_sensor.noise_std",
                 f"must be <= {MAX_NOISE_STD_N:g} N", self.noise_std)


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


#: controller.kind: the blocks of mpfc_drake.diagram.make_controller.
CONTROLLER_KINDS = ("nmpc", "impedance", "feedback_linearization", "predictive_impedance")


@dataclass
class ControllerConfig:
    """The controller block: the NMPC (2.26 / 4.41) or the impedance baseline (3.12, 3.16)."""

    kind: str = "nmpc"
    """nmpc | impedance (3.12, 3.16) | feedback_linearization (Sec. 4.1) |
    predictive_impedance (3.31: the NMPC with the force error in its cost, no admittance)."""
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
    input_cost_reference: str = "held_force"
    """The input cost R of (5.4) is on u - u_ref: ``held_force``, u_ref = -J(q_0)^T f, the torque
    that holds the measured force (Remark 5.1; identical to ``zero`` without contact); ``zero``,
    the literal u, with which the 10 N circle brakes to rest at theta = -5.46 (issue 11)."""
    max_iterations: int = 300
    """Iteration limit of SNOPT / IPOPT per update (a cold start gets 10x). Warm samples
    take a few; the start from rest on a sine of amplitude 0.02 took SNOPT over 100."""
    delay_compensation: bool = False
    """Forward-simulate the model over the force-sensor delay (Sec. 2.3.2)."""
    delay_compensation_method: str = "force_shift"
    """With delay_compensation: ``force_shift`` (the delayed force moved by k^ times the
    measured tool displacement over the delay) | ``forward_simulation`` (Sec. 2.3.2: the arm
    model forward-simulated over the delay from the stored state with the stored inputs)."""
    impedance_stiffness: float = 2000.0
    """Impedance baseline: K_d [N/m] (3.16); feedback_linearization: the stiffness of its
    tangential and transversal error dynamics (with impedance_damping_ratio, impedance_mass)."""
    impedance_damping_ratio: float = 1.0
    """Impedance baseline: damping ratio of M_d, K_d (B_d = 2 zeta sqrt(K_d M_d))."""
    impedance_mass: float = 1.0
    """Impedance baseline: M_d [kg] (3.16)."""
    impedance_force_gain: float = 1.0
    """Impedance baseline: integral gain on the force error [m/(N s)] that moves the
    reference into the surface until the desired force is reached."""
    force_weight: float = 1.0e4
    """predictive_impedance: weight w_f of the force-error residual (3.31) at every node,
    beside weights_w[0:2] on the path error: the steady force is F_d w_f k^ k / (w_1 +
    w_f k^ k) (3.25), 8.33 N of 10 on circle_force at 1e4; 1e5 gives 9.79 N but the torques
    chatter at their bounds (measured, README)."""
    path_speed: float = 0.2
    """Impedance baseline and feedback_linearization: constant theta' [1/s] of the reference
    along the path."""

    def validate(self) -> None:
        _choice("controller.kind", self.kind, CONTROLLER_KINDS)
        _choice("controller.solver", self.solver, ("snopt", "ipopt", "rti"))
        _choice("controller.qp_solver", self.qp_solver, ("clarabel", "osqp"))
        _choice("controller.delay_compensation_method", self.delay_compensation_method,
                ("force_shift", "forward_simulation"))
        _choice("controller.input_cost_reference", self.input_cost_reference,
                ("held_force", "zero"))
        _in_range("controller.period", self.period, MIN_PERIOD_S, MAX_PERIOD_S, " s")
        _require(1 <= self.horizon_steps <= MAX_HORIZON_STEPS, "controller.horizon_steps",
                 f"must be in [1, {MAX_HORIZON_STEPS}]", self.horizon_steps)
        for key, n in (("weights_w", 3), ("weights_r", 3), ("q_bound", 2), ("v_bound", 2),
                       ("u_bound", 2), ("theta_dot_bounds", 2), ("theta_ddot_bounds", 2)):
            _vector(f"controller.{key}", getattr(self, key), n)
        for key in ("weights_w", "weights_r", "q_bound", "v_bound", "u_bound"):
            for i, x in enumerate(getattr(self, key)):
                _positive(f"controller.{key}[{i}]", x)
        for key in ("theta_dot_bounds", "theta_ddot_bounds"):
            lo, hi = getattr(self, key)
            # the run starts at rest (theta' = 0) and must be able to stay there
            _require(lo <= 0.0 <= hi, f"controller.{key}",
                     "must be [lower, upper] with lower <= 0 <= upper (the start at rest)",
                     [lo, hi])
        _require(1 <= self.integrator_substeps <= MAX_INTEGRATOR_SUBSTEPS,
                 "controller.integrator_substeps", f"must be in [1, {MAX_INTEGRATOR_SUBSTEPS}]",
                 self.integrator_substeps)
        _require(1 <= self.max_iterations <= MAX_SOLVER_ITERATIONS, "controller.max_iterations",
                 f"must be in [1, {MAX_SOLVER_ITERATIONS}]", self.max_iterations)
        _positive("controller.impedance_stiffness", self.impedance_stiffness)
        _positive("controller.impedance_damping_ratio", self.impedance_damping_ratio)
        _positive("controller.impedance_mass", self.impedance_mass)
        _positive("controller.impedance_force_gain", self.impedance_force_gain, allow_zero=True)
        _positive("controller.path_speed", self.path_speed, allow_zero=True)
        _positive("controller.force_weight", self.force_weight)
        if self.kind == "predictive_impedance":
            _require(self.solver == "rti", "controller.solver",
                     "must be rti for controller.kind predictive_impedance (its force row is "
                     "in the real-time iteration's Gauss-Newton cost)", self.solver)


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
            _require(self.assumed_stiffness <= MAX_STIFFNESS_N_PER_M,
                     "admittance.assumed_stiffness", f"must be <= {MAX_STIFFNESS_N_PER_M:g} N/m",
                     self.assumed_stiffness)
        _vector("admittance.gamma_bounds", self.gamma_bounds, 2)
        _require(self.gamma_bounds[0] <= 0.0 <= self.gamma_bounds[1], "admittance.gamma_bounds",
                 "must be [lower, upper] with lower <= 0 <= upper", self.gamma_bounds)
        self.estimator.validate()


@dataclass
class SimulationConfig:
    """Simulator settings."""

    duration: float | None = None
    """Simulated time [s]; None: the whole path, (theta_f - theta_0) / theta'_max * 1.05
    + 1 s (the last second at rest at the path end)."""
    plant_time_step: float = 0.0
    """MultibodyPlant time step [s]; 0: continuous plant with an error-controlled integrator."""
    integrator: str = "runge_kutta3"
    """Drake integrator of the continuous plant (runge_kutta3 | runge_kutta5 | ...)."""
    accuracy: float = 1e-6
    """Integrator target accuracy (continuous plant)."""
    max_step: float = 1e-3
    """Largest integrator step [s]."""

    def validate(self) -> None:
        if self.duration is not None:
            _positive("simulation.duration", self.duration)
            _require(self.duration <= MAX_DURATION_S, "simulation.duration",
                     f"must be in (0, {MAX_DURATION_S:g}] s", self.duration)
        _require(self.plant_time_step == 0.0 or self.plant_time_step >= MIN_INTEGRATOR_STEP_S,
                 "simulation.plant_time_step",
                 f"must be 0 (continuous) or >= {MIN_INTEGRATOR_STEP_S:g} s", self.plant_time_step)
        _choice("simulation.integrator", self.integrator,
                ("runge_kutta2", "runge_kutta3", "runge_kutta5", "implicit_euler", "radau3"))
        _in_range("simulation.accuracy", self.accuracy, MIN_ACCURACY, 0.1)
        _require(self.max_step >= MIN_INTEGRATOR_STEP_S, "simulation.max_step",
                 f"must be >= {MIN_INTEGRATOR_STEP_S:g} s", self.max_step)


FAULT_KINDS = ("contact_loss", "sensor_dropout", "force_spike", "solver_failure")


@dataclass
class FaultConfig:
    """A fault injected into a run over [start, start + duration) (issue 18):
    contact_loss: the surface is gone (no contact force); sensor_dropout: the force sensor
    delivers no new samples (the last one is held); force_spike: ``value`` [N] (2 numbers,
    path-plane coordinates) is added to the measured force; solver_failure: every NMPC solve
    is reported failed (exercises the fallback)."""

    kind: str = "contact_loss"
    """contact_loss | sensor_dropout | force_spike | solver_failure."""
    start: float = 0.0
    """Start time [s]."""
    duration: float = 0.0
    """Length of the fault [s]."""
    value: list[float] = field(default_factory=lambda: [20.0, 0.0])
    """force_spike: the force added to the measurement [N]; unused by the other kinds."""

    @property
    def window(self) -> tuple[float, float]:
        return self.start, self.start + self.duration

    def validate(self, key: str) -> None:
        _choice(f"{key}.kind", self.kind, FAULT_KINDS)
        _positive(f"{key}.start", self.start, allow_zero=True)
        _positive(f"{key}.duration", self.duration)
        _vector(f"{key}.value", self.value, 2)
        _require(all(math.isfinite(v) and abs(v) <= 1e3 for v in self.value), f"{key}.value",
                 "must be 2 finite numbers of at most 1000 N", self.value)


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
    faults: list[FaultConfig] = field(default_factory=list)
    """Faults injected into the run (FaultConfig)."""

    def fault_windows(self, kind: str) -> list[tuple[float, float]]:
        """[(start, end), ...] [s] of the faults of one kind."""
        return [f.window for f in self.faults if f.kind == kind]

    def validate(self) -> None:
        """Check every value and the cross-key rules; raise ConfigError on the first bad key."""
        _check_finite(self, "")
        for f in dataclasses.fields(self):
            section = getattr(self, f.name)
            if hasattr(section, "validate"):
                section.validate()
        for i, fault in enumerate(self.faults):
            fault.validate(f"faults[{i}]")
        c = self.controller
        _require(c.period * c.horizon_steps <= 1.0, "controller.horizon_steps",
                 "horizon_steps * period must be <= 1 s", c.horizon_steps)
        _require(self.simulation.plant_time_step <= c.period, "simulation.plant_time_step",
                 f"must be <= controller.period ({c.period})", self.simulation.plant_time_step)
        if c.theta_initial is not None:
            lo, hi = self.path.parameter_range()
            _require(lo <= c.theta_initial <= hi,
                     "controller.theta_initial", "must lie in [path.theta_min, path.theta_max]",
                     c.theta_initial)
        _require(self.simulation.duration is not None or c.theta_dot_bounds[1] > 0,
                 "simulation.duration", "must be given when controller.theta_dot_bounds[1] is 0 "
                 "(the whole path would take forever)", self.simulation.duration)
        if c.kind == "feedback_linearization":
            _require(self.admittance.direction != "tangential", "admittance.direction",
                     "must be normal or axis for controller.kind feedback_linearization (it "
                     "controls the force through the transversal coordinate, Sec. 4.1)",
                     self.admittance.direction)
        if self.environment.kind == "drake_point":
            _require(self.path.kind == "line", "environment.kind",
                     "drake_point needs path.kind line (a flat wall)", self.environment.kind)
        self._validate_run_bounds()

    def _validate_run_bounds(self) -> None:
        """Cross-key rules that keep the run bounded and its start inside the bounds."""
        c, sim = self.controller, self.simulation
        duration = self.duration_s
        samples = duration / c.period
        _require(samples <= MAX_SAMPLES, "simulation.duration",
                 f"must be <= {MAX_SAMPLES} controller periods ({MAX_SAMPLES * c.period:g} s)",
                 duration)
        nyquist = 0.5 / c.period
        _require(self.environment.stiffness_frequency <= nyquist,
                 "environment.stiffness_frequency",
                 f"must be <= {nyquist:g} Hz (half the controller's sampling rate)",
                 self.environment.stiffness_frequency)
        d = self.force_sensor.delay_steps
        _require(d * c.period < duration, "force_sensor.delay_steps",
                 f"the delay must be shorter than the run ({duration:g} s = "
                 f"{samples:.0f} periods)", d)
        env, dt = self.environment, sim.plant_time_step
        if dt > 0.0 and env.kind in ("spring", "hunt_crossley", "ball"):
            table = env.stiffness_table if env.kind == "ball" else []
            k_max = max([env.stiffness + env.stiffness_amplitude, *table])
            dt_max = math.sqrt(DISCRETE_CONTACT_MASS_KG / k_max)
            _require(dt <= dt_max, "simulation.plant_time_step",
                     f"must be <= {dt_max:.3g} s against a {k_max:g} N/m environment "
                     "(explicit contact force: stability), or 0 (continuous)", dt)
        if self.robot.initial_q:
            _require(all(abs(q) <= b for q, b in zip(self.robot.initial_q, c.q_bound,
                                                      strict=True)),
                     "robot.initial_q", f"must lie within controller.q_bound {c.q_bound}",
                     self.robot.initial_q)
        if self.environment.kind != "none" and self.admittance.kind != "none":
            limit = max(abs(self.admittance.desired_force), MIN_NOISE_LIMIT_N)
            _require(self.force_sensor.noise_std <= limit, "force_sensor.noise_std",
                     f"must be <= max(admittance.desired_force, {MIN_NOISE_LIMIT_N:g} N) = "
                     f"{limit:g} N (beyond, the held force of Remark 5.1 is noise)",
                     self.force_sensor.noise_std)
        ve = self.velocity_estimator
        if ve.enabled:
            _require(ve.cutoff_frequency >= MIN_VELOCITY_CUTOFF_HZ,
                     "velocity_estimator.cutoff_frequency",
                     f"must be >= {MIN_VELOCITY_CUTOFF_HZ:g} Hz (a slower low-pass lags the "
                     "NMPC's velocity into instability: measured at 20 Hz on circle_force)",
                     ve.cutoff_frequency)
        if self.environment.kind != "none":
            # A pressing force: the tool pushes on the material; 0 N follows the surface
            # (Fig. 5.18), a pull cannot be exerted by a contact.
            _require(self.admittance.desired_force >= 0.0, "admittance.desired_force",
                     "must be >= 0 (a pressing force) with an environment",
                     self.admittance.desired_force)

    @property
    def duration_s(self) -> float:
        """The simulated time [s]: simulation.duration, or the whole path at the theta' bound
        (5 % slack for the slower approach to theta_f) plus 1 s at rest at its end."""
        if self.simulation.duration is not None:
            return self.simulation.duration
        lo, hi = self.path.parameter_range()
        return round((hi - lo) / self.controller.theta_dot_bounds[1] * 1.05 + 1.0, 3)

    @property
    def assumed_stiffness(self) -> float:
        """k^_e used by the controller [N/m] (one source: admittance or environment)."""
        a = self.admittance.assumed_stiffness
        return self.environment.stiffness if a is None else a


# ----------------------------------------------------------------------------- loading


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses duplicate keys and reads ``1e9`` as a number
    (YAML 1.2 floats; YAML 1.1 needs ``1.0e+9``)."""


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


def load_yaml(text: str, what: str) -> Any:
    """Parse YAML text with duplicate keys refused (ConfigError naming ``what``)."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"{what}: not valid YAML ({problem})") from None


def _coerce(value: Any, hint: Any, key: str) -> Any:
    """``value`` checked against the type ``hint`` of its key: numbers where numbers are
    expected (a string is never split into characters), whole numbers for ints."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, key)
    if origin is list:
        (inner,) = typing.get_args(hint)
        what = "numbers" if inner is float else "[y1, y2] lists"
        _require(isinstance(value, list), key, f"must be a list of {what}", value)
        return [_coerce(v, inner, f"{key}[{i}]") for i, v in enumerate(value)]
    if hint is bool:
        _require(isinstance(value, bool), key, "must be true or false", value)
        return value
    if hint is int:
        ok = (isinstance(value, int) and not isinstance(value, bool)) or (
            isinstance(value, float) and math.isfinite(value) and value.is_integer())
        _require(ok, key, "must be a whole number", value)
        return int(value)
    if hint is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        _require(ok, key, "must be a number", value)
        return float(value)
    if hint is str:
        _require(isinstance(value, str), key, "must be a string", value)
        return value
    return value


def _coerce_section(data: dict, schema: type, prefix: str) -> dict:
    hints = _allowed_keys(schema)
    return {k: _coerce(v, hints[k], f"{prefix}{k}") for k, v in data.items()}


def _allowed_keys(schema: type) -> dict[str, Any]:
    hints = typing.get_type_hints(schema)
    return {f.name: hints[f.name] for f in dataclasses.fields(schema)}


def _check_keys(data: Any, schema: type, prefix: str) -> None:
    """Reject unknown keys with their full dotted name and the allowed ones."""
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'scenario'}: must be a mapping of keys, "
                          f"got {data!r}")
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
    key = key.strip()
    if not key or "" in key.split("."):
        raise ConfigError(f"--set {text}: expected dotted.key=value")
    return key, load_yaml(raw, key)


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


def _load_faults(data: Any) -> list[FaultConfig]:
    if not isinstance(data, list):
        raise ConfigError(f"faults: must be a list of mappings, got {data!r}")
    faults = []
    for i, item in enumerate(data):
        _check_keys(item, FaultConfig, f"faults[{i}].")
        try:
            faults.append(yaml_load_typed(schema=FaultConfig, data=yaml.safe_dump(item)))
        except (RuntimeError, ValueError, TypeError) as e:
            raise ConfigError(f"faults[{i}]: {str(e).splitlines()[0]}") from None
    return faults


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
            section = _coerce_section(data[key], schema, key + ".")
            try:
                kwargs[key] = yaml_load_typed(schema=schema, data=yaml.safe_dump(section))
            except (RuntimeError, ValueError, TypeError) as e:
                msg = str(e).splitlines()[0]
                raise ConfigError(f"{key}: {msg}") from None
        elif key == "faults":
            kwargs[key] = _load_faults(data[key])
        else:
            kwargs[key] = str(data[key])
    scenario = Scenario(**kwargs)
    scenario.validate()
    return scenario


def load_scenario(name_or_path: str, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load a scenario by name (diagrams/NAME.yaml) or file path, then apply overrides."""
    path = resolve_scenario_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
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
    return scenario_from_dict(data, overrides)


def set_duration(scenario: Scenario, duration: float | None, key: str = "--duration") -> None:
    """Replace simulation.duration by a command-line ``duration`` [s] (None: keep it) and
    check the scenario again (the run bounds depend on it)."""
    if duration is None:
        return
    _require(math.isfinite(duration) and 0.0 < duration <= MAX_DURATION_S, key,
             f"must be > 0 and <= {MAX_DURATION_S:g} s", duration)
    scenario.simulation.duration = float(duration)
    scenario.validate()


def dump_scenario(scenario: Scenario) -> str:
    """The resolved scenario as YAML (every key, defaults included)."""
    return yaml_dump_typed(scenario)
