"""The scenario schema: one dataclass a section, each key with its unit in its docstring.

Types are read by Drake's ``yaml_load_typed`` (mpfc_drake.config.loader); the allowed
ranges are checked by mpfc_drake.config.checks.
"""

import copy
import copyreg
import dataclasses
import math
import typing
from dataclasses import dataclass, field

from pydrake.common.schema import (
    Deterministic,
    DeterministicVectorX,
    Gaussian,
    GaussianVectorX,
    Uniform,
    UniformDiscrete,
    UniformVectorX,
)
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

TWO_PI = 2.0 * math.pi

#: A ``randomization:`` value: one of Drake's schema distributions (pydrake.common.schema,
#: YAML tags !Uniform, !Gaussian, ...) or a plain number (mpfc_drake.randomization).
Distribution = typing.Union[float, Deterministic, Gaussian, Uniform,  # noqa: UP007
                            UniformDiscrete, DeterministicVectorX, GaussianVectorX,
                            UniformVectorX]


@dataclass
class PathConfig:
    """The geometric path p(theta) (SPEC section 3) [m]. The planar arm: a curve in the arm's
    plane, coordinates measured from joint 2's axis (y1 horizontal, y2 vertical, up); the
    seven-joint arm: a curve in the robot's base frame (x, y, z). The defaults are the
    planar arm's; the seven-joint arm's are ARM_DEFAULTS'."""

    kind: str = "circle"
    """The planar arm: circle | sine | line | spline; the seven-joint arm: helix (Frenet
    frame) | latitude_circle (on the ball; surface frame) | line (on the table; n in the
    table's plane, b the table normal)."""
    center: list[float] = field(default_factory=lambda: [0.4, 0.55])
    """circle: its center (y1c, y2c) [m]; helix: the axis point at theta = 0 (3) [m]."""
    radius: float = 0.1
    """circle, helix: the radius r_c [m]."""
    amplitude: float = 0.01
    """sine: the amplitude a [m] (5.5a)."""
    rise: float = 0.1
    """helix: the rise per turn (2 pi of theta) [m]."""
    polar_angle_deg: float = 60.0
    """latitude_circle: the circle's angle from the ball's top [deg]."""
    start: list[float] = field(default_factory=lambda: [0.45, 0.4])
    """sine, line: the start point y0 [m] (one coordinate an axis of the arm's plane or
    of the base frame)."""
    end: list[float] = field(default_factory=lambda: [0.45, 0.55])
    """sine, line: the end point yf [m]."""
    points: list[list[float]] = field(default_factory=list)
    """spline: its through-points [[y1, y2], ...] [m] (at least 3)."""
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


@dataclass
class SurfaceConfig:
    """The rigid geometry the seven-joint arm's tool presses on (paths.py's Ball and Table),
    base frame [m]. The planar arm presses on the path-shaped wall of ``environment``
    instead (its surface is the path): kind none there."""

    kind: str = "none"
    """none (free space, or the planar arm's path-shaped wall) | ball | table."""
    center: list[float] = field(default_factory=lambda: [0.55, 0.0, 0.30])
    """ball: its centre [m]."""
    radius: float = 0.12
    """ball: its radius [m]."""
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.25])
    """table: a point of its plane [m]."""
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    """table: its unit normal out of the material (up)."""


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


@dataclass
class RobotConfig:
    """The KUKA LWR IV: its tool, joint friction and start (one entry a joint of the arm's
    active joints: 2 and 4 on the planar arm, all seven on the other)."""

    tool_length: float = 0.0
    """Tool (pen) length beyond the flange along link 7's z axis [m]."""
    friction_viscous: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Viscous joint friction of the plant [N m s/rad], one a joint."""
    friction_coulomb: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Coulomb joint friction of the plant [N m], one a joint, smoothed by tanh."""
    friction_smoothing_velocity: float = 0.01
    """Velocity [rad/s] of the tanh that smooths the Coulomb friction."""
    model_friction_scale: float = 1.0
    """Controller's friction model = plant's times this (1: exact; 0: friction unmodelled)."""
    initial_q: list[float] = field(default_factory=list)
    """Initial joint positions [rad], one a joint; empty: the inverse kinematics to the path
    start (the seven-joint arm: at rest, its redundancy resolved towards ``posture``)."""
    elbow: float = 1.0
    """The planar arm: the sign of q4 chosen by the inverse kinematics when initial_q is
    empty (+1 or -1)."""
    posture: list[float] = field(default_factory=list)
    """The seven-joint arm: the posture q_p [rad] (7) that resolves the redundancy (the
    start's inverse kinematics' tie-break, the null-space pull); empty:
    lwr7.robot.POSTURE_RAD."""


@dataclass
class ForceSensorConfig:
    """Force sensor: sample-and-hold at the controller period, delay, Gaussian noise."""

    delay_steps: int = 0
    """Measurement delay d, a whole number of controller periods."""
    noise_std: float = 0.0
    """Standard deviation of the additive Gaussian noise per axis [N]."""
    seed: int = 0
    """Seed of the noise generator."""


@dataclass
class VelocityEstimatorConfig:
    """Joint-velocity estimate: difference quotient of sampled q plus a first-order low-pass
    (Sec. 5.2.1)."""

    enabled: bool = False
    """False: the controller receives the true joint velocity (nominal simulations)."""
    cutoff_frequency: float = 100.0
    """Low-pass cut-off [Hz]."""


#: controller.kind: the blocks of mpfc_drake.diagram.make_controller.
CONTROLLER_KINDS = ("nmpc", "impedance", "feedback_linearization", "predictive_impedance")


@dataclass
class ControllerConfig:
    """The controller block: the NMPC (2.26 / 4.41) or the impedance baseline (3.12, 3.16).
    The defaults are the planar arm's (joints 2 and 4); the seven-joint arm's are
    ARM_DEFAULTS' (the NMPC on all seven joints, a 3-D tool point, bounds from the URDF)."""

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
    """W = diag(w1, w2, w3) on (e1, e2, theta - theta_f) (5.4): one a coordinate of the
    path error e = y - p~(theta, gamma) (2 in the plane, 3 in the base frame), then the
    timing law's."""
    weights_r: list[float] = field(default_factory=lambda: [0.5, 0.5, 1e-4])
    """R = diag(r1, r2, r3) on (u2, u4, v) (5.4): one a joint, then v."""
    q_bound: list[float] = field(default_factory=lambda: [2.09, 2.09])
    """|q2|, |q4| bound [rad], one a joint; the seven-joint arm: empty (the URDF's |q_i|
    limits times limit_fraction)."""
    v_bound: list[float] = field(default_factory=lambda: [0.5, 0.5])
    """|q2'|, |q4'| bound [rad/s], one a joint; the seven-joint arm: empty (the URDF's
    limits times limit_fraction)."""
    u_bound: list[float] = field(default_factory=lambda: [6.0, 3.0])
    """|u2|, |u4| torque bound [N m] (torque without the gravity term), one a joint; the
    seven-joint arm: empty (the URDF's torque limits times limit_fraction less max |g_i(q)|
    along the path, task.py)."""
    limit_fraction: float = 0.95
    """The seven-joint arm: its OCP's joint position, velocity and torque bounds as this
    fraction of the URDF's limits, in (0, 1] (a margin for what the plan does between its
    nodes); the planar arm's bounds are q_bound, v_bound, u_bound."""
    weights_joint_velocity: list[float] = field(default_factory=list)
    """Redundancy (ocp/cost.py): w_v of the residual rows sqrt(w_v) q' at every node, one a
    joint [cost per (rad/s)^2]; empty: none (the planar problem)."""
    weights_posture: list[float] = field(default_factory=list)
    """Redundancy: w_p of the rows sqrt(w_p) (q - posture) at every node, one a joint [cost
    per rad^2]; empty: none."""
    posture: list[float] = field(default_factory=list)
    """Redundancy: the posture [rad] of those rows, one a joint (with weights_posture); the
    seven-joint arm: empty (robot.posture)."""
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
    the literal u, with which the 10 N circle brakes to rest at theta = -5.46."""
    max_iterations: int = 300
    """Iteration limit of SNOPT / IPOPT per update (a cold start gets 10x). Warm samples
    take a few; the start from rest on a sine of amplitude 0.02 took SNOPT over 100."""
    delay_compensation: bool = False
    """Forward-simulate the model over the force-sensor delay (Sec. 2.3.2)."""
    delay_compensation_method: str = "force_shift"
    """With delay_compensation: ``force_shift`` (the delayed force moved by k^ times the
    measured tool displacement over the delay) | ``forward_simulation`` (Sec. 2.3.2: the arm
    model forward-simulated over the delay from the stored state with the stored inputs)."""
    contact_torque_lowpass: float = 0.5
    """Time constant of the first-order low-pass of the held contact torque J(q_0)^T f of the
    OCP's arm model (5.2a, Remark 5.1) in multiples of the force delay
    (force_sensor.delay_steps periods; mpfc_drake.admittance): a delayed force fed back on
    the arm keeps it bouncing on a stiff wall (gone from 0.25 on; a spike in the measured
    force then pushes the arm for longer: 0.5 measured as the trade-off,
    benchmarks/RESULTS.md). 0, or no delay: the torque as measured."""
    velocity_lag_compensation: bool = False
    """With velocity_estimator.enabled: add to the estimated velocity the model's difference
    between the velocity at t_k and its mean over the last period (the difference quotient
    of Sec. 5.2.1 is half a period late), from the last sample's state and input (5.2a).
    The seven-joint arm's light wrist needs it: without it the loop oscillates at the
    Nyquist frequency."""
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
    chatter at their bounds (benchmarks/RESULTS.md)."""
    path_speed: float = 0.2
    """Impedance baseline and feedback_linearization: constant theta' [1/s] of the reference
    along the path."""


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
    delay_phase_margin: float | None = 45.0
    """Phase margin [deg] in (0, 90) that the zero-stiffness admittance's damping keeps
    against the force loop's delay, (force_sensor.delay_steps + 1) controller periods: b is
    the damping rule's or the smallest b with this margin, whichever is larger
    (admittance.delay_aware_damping). Only when ``damping`` is None; None: the rule alone."""
    stiffness: float = 0.0
    """Admittance stiffness k_d [N/m] (nominal only; zero for zero_stiffness)."""
    assumed_stiffness: float | None = None
    """Environment stiffness k^_e the controller assumes [N/m]; None: environment.stiffness."""
    gamma_bounds: list[float] = field(default_factory=lambda: [-0.05, 0.05])
    """Bounds on the path offset gamma [m]."""
    estimator: StiffnessEstimatorConfig = field(default_factory=StiffnessEstimatorConfig)
    """The stiffness estimator of admittance.kind adaptive."""


#: simulation.simulator.integration_scheme: Drake's integration schemes this project accepts
#: (a subset of pydrake.systems.analysis.GetIntegrationSchemes()).
INTEGRATORS = ("runge_kutta2", "runge_kutta3", "runge_kutta5", "implicit_euler", "radau3")


#: simulation.plant's string keys: the values this project accepts (Drake's own; the
#: hydroelastic models need hydroelastic geometry, which the stations do not give).
PLANT_CHOICES = {
    "contact_model": ("point", "hydroelastic_with_fallback"),
    "discrete_contact_approximation": ("", "tamsi", "sap", "similar", "lagged"),
    "contact_surface_representation": ("triangle", "polygon"),
}
#: The former keys of the simulation section, aliases of the Drake config keys they name
#: (read by the loader as the new key; the attributes stay readable and writable).
SIMULATION_ALIASES = {"plant_time_step": ("plant", "time_step"),
                      "integrator": ("simulator", "integration_scheme"),
                      "accuracy": ("simulator", "accuracy"),
                      "max_step": ("simulator", "max_step_size")}


def _simulator_default() -> SimulatorConfig:
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=1e-3,
                           accuracy=1e-6, use_error_control=True)


def _alias(section: str, key: str) -> property:
    return property(lambda self: getattr(getattr(self, section), key),
                    lambda self, value: setattr(getattr(self, section), key, value),
                    doc=f"The former key of ``{section}.{key}``.")


@dataclass
class SimulationConfig:
    """Simulator settings: Drake's own config types, ``make_simulator`` applying
    ``simulator`` with ApplySimulatorConfig and the stations building their plant with
    AddMultibodyPlant(``plant``). The former keys are aliases (SIMULATION_ALIASES):
    ``plant_time_step`` = plant.time_step, ``integrator`` = simulator.integration_scheme,
    ``accuracy`` = simulator.accuracy, ``max_step`` = simulator.max_step_size."""

    duration: float | None = None
    """Simulated time [s]; None: the whole path, (theta_f - theta_0) / theta'_max * 1.05
    + 1 s (the last second at rest at the path end)."""
    simulator: SimulatorConfig = field(default_factory=_simulator_default)
    """Drake's SimulatorConfig of the continuous plant (integration_scheme runge_kutta3 |
    runge_kutta5 | ..., max_step_size [s] 1e-3, accuracy 1e-6, use_error_control on),
    applied when plant.time_step is 0 (a discrete plant keeps the Simulator's default)."""
    plant: MultibodyPlantConfig = field(
        default_factory=lambda: MultibodyPlantConfig(time_step=0.0))
    """Drake's MultibodyPlantConfig: time_step [s] (0: a continuous plant with an
    error-controlled integrator) and the contact settings of Drake's own contact
    (environment.kind drake_point: penetration_allowance [m], stiction_tolerance [m/s],
    contact_model, discrete_contact_approximation)."""

    plant_time_step = _alias("plant", "time_step")
    integrator = _alias("simulator", "integration_scheme")
    accuracy = _alias("simulator", "accuracy")
    max_step = _alias("simulator", "max_step_size")

    def simulator_config(self) -> SimulatorConfig:
        """Drake's SimulatorConfig of the continuous plant (``simulator``)."""
        return self.simulator

    def __eq__(self, other) -> bool:
        """The same settings (Drake's config types compare by identity: here by fields)."""
        return isinstance(other, SimulationConfig) and _as_tuple(self) == _as_tuple(other)


def _as_tuple(sim: SimulationConfig) -> tuple:
    return (sim.duration, *(tuple(getattr(c, f.name) for f in c.__fields__)
                            for c in (sim.simulator, sim.plant)))


def _drake_config_reduce(config):
    """Pickle Drake's config types (Scenario objects cross process boundaries) by their
    fields."""
    return _drake_config, (type(config), {f.name: getattr(config, f.name)
                                          for f in config.__fields__})


def _drake_config(kind, fields: dict):
    return kind(**fields)


for _kind in (SimulatorConfig, MultibodyPlantConfig):
    copyreg.pickle(_kind, _drake_config_reduce)


FAULT_KINDS = ("contact_loss", "sensor_dropout", "force_spike", "solver_failure")


@dataclass
class FaultConfig:
    """A fault injected into a run over [start, start + duration):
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


#: The arm of a scenario file without the top-level ``arm`` key: the thesis's planar
#: configuration of the LWR IV (joints 2 and 4 actuated, Sec. 5.1.1).
PLANAR_ARM = "planar"
#: The arm of a file with ``arm: lwr7``: the LWR IV with all seven joints actuated.
LWR7_ARM = "lwr7"
#: The LWR IV's configurations by their active joints (the thesis's numbering, 1 at the
#: base): a file's top-level ``arm`` names one (planar, lwr7) or lists its joints
#: (``arm: {joints: [2, 4]}``); no ``arm``: planar.
ARM_JOINTS = {PLANAR_ARM: (2, 4), LWR7_ARM: (1, 2, 3, 4, 5, 6, 7)}


def fault_windows(faults: list[FaultConfig], kind: str) -> list[tuple[float, float]]:
    """[(start, end), ...] [s] of the ``faults`` of one kind."""
    return [f.window for f in faults if f.kind == kind]


def spike_windows(faults: list[FaultConfig]) -> list[tuple[float, float, list[float]]]:
    """[(start, end, force [N]), ...] of the force_spike ``faults``."""
    return [(*f.window, list(f.value)) for f in faults if f.kind == "force_spike"]


@dataclass
class Scenario:
    """One simulated study of either arm: the arm, path, surface, environment, robot,
    sensors, controller and admittance. ``Scenario()`` has the planar arm's defaults,
    :func:`default_scenario` either arm's (ARM_DEFAULTS); a file's ``arm`` picks them."""

    arm: str = PLANAR_ARM
    """The LWR IV's configuration (ARM_JOINTS): planar (joints 2 and 4, Sec. 5.1.1; a file
    without ``arm``) | lwr7 (all seven); in a file also ``{joints: [2, 4]}`` or
    ``{joints: [1, 2, 3, 4, 5, 6, 7]}``."""
    name: str = "unnamed"
    description: str = ""
    path: PathConfig = field(default_factory=PathConfig)
    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    """The seven-joint arm's ball or table (none on the planar arm: its surface is the
    path-shaped wall of ``environment``)."""
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    force_sensor: ForceSensorConfig = field(default_factory=ForceSensorConfig)
    """The sampled, delayed, noisy force of Remark 5.1 (2-D in the arm's plane, 3-D in the
    base frame)."""
    velocity_estimator: VelocityEstimatorConfig = field(default_factory=VelocityEstimatorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    admittance: AdmittanceConfig = field(default_factory=AdmittanceConfig)
    """The admittance; on the seven-joint arm ``direction`` normal | tangential | binormal
    names the axis a of the path's frame (paths.py) and the tool presses F_d along -a, into
    the surface (the ball's normal and the table line's binormal point out of it)."""
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    faults: list[FaultConfig] = field(default_factory=list)
    """Faults injected into the run (FaultConfig; a force_spike's value: one number an axis
    of the measured force)."""
    random_seed: int = 0
    """Seed of the RandomGenerator of the scenario's Monte Carlo samples
    (mpfc_drake.monte_carlo)."""
    randomization: dict[str, Distribution] = field(default_factory=dict)
    """Scenario keys drawn at random in a Monte Carlo sample: dotted key -> Drake schema
    distribution (mpfc_drake.randomization); empty: the scenario is deterministic."""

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

    @property
    def active_joints(self) -> tuple[int, ...]:
        """The LWR IV's actuated joints of the scenario's arm (ARM_JOINTS, 1 at the base)."""
        return ARM_JOINTS[self.arm]

    def fault_windows(self, kind: str) -> list[tuple[float, float]]:
        """[(start, end), ...] [s] of the faults (its ``faults`` section) of one kind."""
        return fault_windows(self.faults, kind)

    def spike_windows(self) -> list[tuple[float, float, list[float]]]:
        """[(start, end, force [N]), ...] of the force_spike faults."""
        return spike_windows(self.faults)


_SEVEN = len(ARM_JOINTS[LWR7_ARM])
#: Each arm's defaults where they differ from the dataclasses' (the planar arm's), by
#: section: the seven-joint arm follows a helix in its base frame, with the real-time
#: iteration on all seven joints, its bounds from the URDF (empty lists) and the
#: redundancy's costs on q' and on q - robot.posture (ocp/cost.py).
ARM_DEFAULTS: dict[str, dict[str, dict[str, typing.Any]]] = {
    PLANAR_ARM: {},
    LWR7_ARM: {
        "path": {"kind": "helix", "center": [0.5, 0.0, 0.5], "start": [0.45, -0.15, 0.25],
                 "end": [0.45, 0.15, 0.25]},
        "robot": {"friction_viscous": [0.0] * _SEVEN, "friction_coulomb": [0.0] * _SEVEN},
        "controller": {"solver": "rti", "weights_w": [5e8, 5e8, 5e8, 10.0],
                       "weights_r": [0.5] * _SEVEN + [1e-4], "q_bound": [], "v_bound": [],
                       "u_bound": [], "weights_joint_velocity": [1.0] * _SEVEN,
                       "weights_posture": [10.0] * _SEVEN},
    },
}


def default_scenario(arm: str = PLANAR_ARM) -> Scenario:
    """The defaults of a scenario of ``arm`` (a name of ARM_JOINTS): the dataclasses'
    defaults with the arm's ARM_DEFAULTS."""
    scenario = Scenario(arm=arm)
    for section, values in ARM_DEFAULTS[arm].items():
        setattr(scenario, section, dataclasses.replace(getattr(scenario, section),
                                                       **copy.deepcopy(values)))
    return scenario
