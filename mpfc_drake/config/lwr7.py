"""The seven-joint LWR IV's scenario schema: a scenario file with ``arm: lwr7``.

The same mechanism as the planar schema (mpfc_drake.config.schema / loader / checks): a
dataclass a section, read by Drake's ``yaml_load_typed`` (unknown keys and wrong types
refused by :func:`~mpfc_drake.config.loader.load_typed`), then ``--set dotted.key=value``
overrides, then the range and cross-key checks, each a ConfigError of one line naming the
key. The planar sections that mean the same here are reused as they are: ``controller``
(its seven-joint defaults, the bounds from the URDF: Lwr7ControllerConfig), ``environment``
(the contact law of Ch. 3.4: kind, stiffness, damping, friction), ``force_sensor`` (the
sampled, delayed, noisy 3-D force of Remark 5.1), ``velocity_estimator`` (Sec. 5.2.1, on
the seven joints) and ``simulation`` (Drake's integrator). Coordinates: the robot's base
frame (lwr7/robot.py), metres.
"""

import math
from dataclasses import dataclass, field
from typing import Any

from mpfc_drake.config.checks import (
    ControllerShape,
    _check_finite,
    _choice,
    _positive,
    _vector,
    check_admittance_law,
    check_controller,
    check_controller_run,
    check_environment,
    check_fault,
    check_force_sensor,
    check_sensing,
    check_simulation,
    check_velocity_estimator,
    require,
)
from mpfc_drake.config.distributions import check_randomization
from mpfc_drake.config.schema import (
    ARM_JOINTS,
    LWR7_ARM,
    PLANAR_ARM,
    TWO_PI,
    AdmittanceConfig,
    ControllerConfig,
    DerivedSettings,
    Distribution,
    EnvironmentConfig,
    FaultConfig,
    ForceSensorConfig,
    SimulationConfig,
    VelocityEstimatorConfig,
)

SURFACE_KINDS = ("none", "ball", "table")
PATH_KINDS = ("helix", "latitude_circle", "line")
#: The contact laws of lwr7/environment.py's SurfaceContact (environment.kind).
LWR7_CONTACT_LAWS = ("spring", "hunt_crossley")
ADMITTANCE_KINDS = ("none", "nominal", "zero_stiffness")
#: admittance.direction: an axis of the path's frame (lwr7/paths.py AXES).
DIRECTIONS = ("normal", "tangential", "binormal")
NJOINTS = len(ARM_JOINTS[LWR7_ARM])


@dataclass
class Lwr7SurfaceConfig:
    """The rigid geometry the tool presses on (lwr7/surfaces.py), base frame [m]."""

    kind: str = "none"
    """none (free space) | ball | table."""
    center: list[float] = field(default_factory=lambda: [0.55, 0.0, 0.30])
    """ball: its centre [m]."""
    radius: float = 0.12
    """ball: its radius [m]."""
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.25])
    """table: a point of its plane [m]."""
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    """table: its unit normal out of the material (up)."""


@dataclass
class Lwr7PathConfig:
    """The 3-D path p(theta) (lwr7/paths.py), base frame [m]."""

    kind: str = "helix"
    """helix (Frenet frame) | latitude_circle (on the ball; surface frame) | line (on the
    table; n in the table's plane, b the table normal)."""
    center: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.5])
    """helix: the axis point at theta = 0 [m]."""
    radius: float = 0.1
    """helix: radius [m]."""
    rise: float = 0.1
    """helix: rise per turn (2 pi of theta) [m]."""
    polar_angle_deg: float = 60.0
    """latitude_circle: the circle's angle from the ball's top [deg]."""
    start: list[float] = field(default_factory=lambda: [0.45, -0.15, 0.25])
    """line: start point on the table [m]."""
    end: list[float] = field(default_factory=lambda: [0.45, 0.15, 0.25])
    """line: end point on the table [m]."""
    theta_min: float = -TWO_PI
    """Lower end theta_0 of the path parameter [1]: the start."""
    theta_max: float = 0.0
    """Upper end theta_f of the path parameter [1]."""

    def parameter_range(self) -> tuple[float, float]:
        """(theta_0, theta_f) of the followed path [1] (one lap)."""
        return self.theta_min, self.theta_max


@dataclass
class Lwr7RobotConfig:
    """The seven-joint arm (models/lwr4.urdf; its joint limits are the URDF's)."""

    tool_length: float = 0.0
    """Tool length beyond the flange along link 7's z axis [m]."""
    posture: list[float] = field(default_factory=list)
    """The posture q_p [rad] (7) that resolves the redundancy: the start's inverse
    kinematics' tie-break (null-space pull); empty: lwr7.robot.POSTURE_RAD."""
    initial_q: list[float] = field(default_factory=list)
    """The start [rad] (7); empty: inverse kinematics to p(theta_min), at rest."""


@dataclass
class Lwr7ControllerConfig(ControllerConfig):
    """The controller section (ControllerConfig) with the seven-joint arm's defaults: the
    n-joint NMPC (4.41) on the seven joints, its bounds from the URDF's limits."""

    solver: str = "rti"
    """rti (real-time iteration) | snopt."""
    weights_w: list[float] = field(default_factory=lambda: [5e8, 5e8, 5e8, 10.0])
    """W on (e (3), theta - theta_f) (5.4): e = y - p~(theta, gamma) in the base frame [m]."""
    weights_r: list[float] = field(default_factory=lambda: [0.5] * 7 + [1e-4])
    """R on (u (7), v) (5.4): the joint torques [N m] and the timing law's input."""
    q_bound: list[float] = field(default_factory=list)
    """Empty: the URDF's |q_i| limits times limit_fraction."""
    v_bound: list[float] = field(default_factory=list)
    """Empty: the URDF's |q'_i| limits times limit_fraction."""
    u_bound: list[float] = field(default_factory=list)
    """Empty: the URDF's torque limits times limit_fraction less max |g_i(q)| along the
    path (lwr7/controller.py)."""
    weights_joint_velocity: list[float] = field(default_factory=lambda: [1.0] * 7)
    """The redundancy cost on q' (7) [1/(rad/s)^2]: damps the self-motion."""
    weights_posture: list[float] = field(default_factory=lambda: [10.0] * 7)
    """The redundancy cost on q - q_p (7) [1/rad^2] (q_p: robot.posture): holds it."""
    limit_fraction: float = 0.95
    """The OCP's joint position, velocity and torque bounds as this fraction of the URDF's
    limits (0, 1]: a margin for what the plan does between its nodes."""


#: The seven-joint arm's controller section: the NMPC on all seven joints, a 3-D tool point.
LWR7_CONTROLLER = ControllerShape(NJOINTS, 3, ("nmpc",), ("rti", "snopt"),
                                  limits_from_urdf=True)


@dataclass
class Lwr7Scenario(DerivedSettings):
    """One seven-joint run: path, surface, contact law, robot, controller, admittance
    (duration_s and assumed_stiffness: the planar rules, DerivedSettings)."""

    arm: str = LWR7_ARM
    """lwr7 (in a file also ``{joints: [1, 2, 3, 4, 5, 6, 7]}``): marks the file as a
    seven-joint scenario (the planar files have no ``arm``, or ``arm: planar``)."""
    name: str = "unnamed"
    description: str = ""
    path: Lwr7PathConfig = field(default_factory=Lwr7PathConfig)
    surface: Lwr7SurfaceConfig = field(default_factory=Lwr7SurfaceConfig)
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    robot: Lwr7RobotConfig = field(default_factory=Lwr7RobotConfig)
    controller: Lwr7ControllerConfig = field(default_factory=Lwr7ControllerConfig)
    admittance: AdmittanceConfig = field(default_factory=AdmittanceConfig)
    """The planar section: ``direction`` normal | tangential | binormal names the axis a of
    the path's frame (lwr7/paths.py) and the tool presses F_d along -a, into the surface
    (the ball's normal and the table line's binormal point out of it); kind none | nominal |
    zero_stiffness (not adaptive); ``axis`` and ``estimator`` are not used."""
    force_sensor: ForceSensorConfig = field(default_factory=ForceSensorConfig)
    """The planar section (systems/force_sensor.py on the 3-D contact force): the NMPC reads
    its sample; admittance.make_admittance's delay-aware damping reads its delay."""
    velocity_estimator: VelocityEstimatorConfig = field(
        default_factory=VelocityEstimatorConfig)
    """The planar section (systems/velocity_estimator.py on the seven joints)."""
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    faults: list[FaultConfig] = field(default_factory=list)
    """The planar section: faults injected into the run (a force_spike's value: 3 numbers
    [N], base frame)."""
    random_seed: int = 0
    """The planar key: the seed of the scenario's Monte Carlo samples."""
    randomization: dict[str, Distribution] = field(default_factory=dict)
    """The planar key: dotted key -> Drake schema distribution (mpfc_drake.randomization)."""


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


def _unit_vector(key: str, v: list[float]) -> None:
    _vector(key, v, 3)
    require(abs(math.sqrt(sum(x * x for x in v)) - 1.0) <= 1e-9, key, "must be a unit vector",
            v)


def check_lwr7_scenario(s: Lwr7Scenario) -> None:
    """The ranges and cross-key rules; ConfigError naming the first bad key."""
    _check_finite(s, "")
    require(s.arm == LWR7_ARM, "arm", f"must be {LWR7_ARM} in a seven-joint scenario (its "
            "sections are the seven-joint arm's; a planar file has no arm)", s.arm)
    check_randomization(s, NJOINTS)
    p, sf, r, c, a = s.path, s.surface, s.robot, s.controller, s.admittance
    _choice("surface.kind", sf.kind, SURFACE_KINDS)
    _vector("surface.center", sf.center, 3)
    _positive("surface.radius", sf.radius)
    _vector("surface.point", sf.point, 3)
    _unit_vector("surface.normal", sf.normal)
    _choice("path.kind", p.kind, PATH_KINDS)
    for key in ("center", "start", "end"):
        _vector(f"path.{key}", getattr(p, key), 3)
    _positive("path.radius", p.radius)
    require(0.0 < p.polar_angle_deg < 180.0, "path.polar_angle_deg", "must be in (0, 180) deg",
            p.polar_angle_deg)
    require(p.theta_max > p.theta_min, "path.theta_max", "must exceed path.theta_min",
            p.theta_max)
    needs = {"latitude_circle": "ball", "line": "table"}
    if p.kind in needs:
        require(sf.kind == needs[p.kind], "surface.kind",
                f"must be {needs[p.kind]} for path.kind {p.kind} (the path lies on it)", sf.kind)
    check_environment(s.environment)
    if sf.kind == "none":
        require(s.environment.kind == "none", "environment.kind",
                "must be none in free space (surface.kind none)", s.environment.kind)
    else:
        _choice("environment.kind", s.environment.kind, LWR7_CONTACT_LAWS)
    _positive("robot.tool_length", r.tool_length, allow_zero=True)
    for key in ("posture", "initial_q"):
        require(len(getattr(r, key)) in (0, NJOINTS), f"robot.{key}",
                f"must be empty or a list of {NJOINTS} angles [rad]", getattr(r, key))
    check_controller(c, LWR7_CONTROLLER)
    require(0.0 < c.limit_fraction <= 1.0, "controller.limit_fraction", "must be in (0, 1]",
            c.limit_fraction)
    require(c.theta_initial is None, "controller.theta_initial", "must be null on this arm "
            "(the run starts at rest at path.theta_min)", c.theta_initial)
    _choice("admittance.kind", a.kind, ADMITTANCE_KINDS)
    _choice("admittance.direction", a.direction, DIRECTIONS)
    check_admittance_law(a)
    if a.kind != "none":
        require(sf.kind != "none", "admittance.kind",
                "must be none in free space (surface.kind none: no force to control)", a.kind)
        require(a.desired_force > 0.0, "admittance.desired_force",
                "must be > 0 N (a pressing force)", a.desired_force)
    check_force_sensor(s.force_sensor)
    check_velocity_estimator(s.velocity_estimator)
    check_simulation(s.simulation)
    check_controller_run(s)
    check_sensing(s)
    for i, fault in enumerate(s.faults):
        check_fault(fault, f"faults[{i}]", size=3)
