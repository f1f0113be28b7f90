"""The n-joint NMPC block on the seven-joint station (issue 17, stage 1).

    Lwr7Station --state (q, q')--> NmpcController --u--> Lwr7Station
               --contact_force---> (measured_force)

Full-state measurement (as the thesis's circle_pf), no sensor model; free space, or a ball
or a table with the admittance along a direction of the path's frame. The OCP is the planar one's
mechanism for n = 7 joints and the 3-D tool point (ocp/layout.py), its bounds the LWR IV's
joint limits read from the URDF (lwr7/robot.py's JointLimits, one source of truth), the
redundancy resolved by the joint-velocity and posture rows of ocp/cost.py.
The tasks (:func:`task`): issue 17's helix in free space, its table line pressed along the
table normal (the line's binormal, turned into the table) and its ball's circle of latitude
pressed along the ball's normal (turned inwards), with the zero-stiffness admittance (4.37)
on a spring surface. Stage 1's checks, not the scenarios (their config keys are issue 17's
other stage). Used by tests/test_ocp_n_joints.py and benchmarks/bench_lwr7_nmpc.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from mpfc_drake.admittance import Admittance, ForceDirection
from mpfc_drake.config import EnvironmentConfig
from mpfc_drake.lwr7.log import add_lwr7_loggers, collect_lwr7_log
from mpfc_drake.lwr7.paths import Path3D, issue17_helix
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.lwr7.surfaces import Ball, Table
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.systems.controller_base import DIAGNOSTICS
from mpfc_drake.systems.nmpc import NmpcController


@dataclass(frozen=True)
class FreeSpaceWeights:
    """The cost's weights (5.4) for the seven-joint tool point: ``path`` on each of the
    m = 3 path-error coordinates [1/m^2], ``theta`` on theta - theta_f, ``torque`` on each
    u_i [1/(N m)^2], ``timing`` on v, ``joint_velocity`` on each q_i' [1/(rad/s)^2],
    ``posture`` on each q_i - posture_i [1/rad^2] (the redundancy rows, ocp/cost.py)."""

    path: float = 5e8
    theta: float = 10.0
    torque: float = 0.5
    timing: float = 1e-4
    joint_velocity: float = 1.0
    posture: float = 1.0


def free_space_settings(robot: Lwr7Model, path: Path3D, period_s: float = 0.003,
                        horizon_steps: int = 10, weights: FreeSpaceWeights = FreeSpaceWeights(),
                        posture: np.ndarray = POSTURE_RAD,
                        theta_dot_bounds: tuple[float, float] = (0.0, 0.4),
                        theta_ddot_bounds: tuple[float, float] = (-10.0, 10.0)) -> OcpSettings:
    """The OCP settings of a free-space path on the n-joint arm: bounds from the robot's
    joint limits (|q_i| <= min(-lower_i, upper_i), |q_i'|, |u_i| <= the URDF's velocity and
    effort limits), the weights, the posture [rad], theta_f = the path's end."""
    lim, n = robot.limits, robot.nq
    return OcpSettings(
        period_s=period_s, horizon_steps=horizon_steps,
        weights_w=(weights.path,) * 3 + (weights.theta,),
        weights_r=(weights.torque,) * n + (weights.timing,),
        q_bound=tuple(np.minimum(-lim.lower_rad, lim.upper_rad)),
        v_bound=tuple(lim.velocity_rad_per_s), u_bound=tuple(lim.effort_N_m),
        theta_bounds=(path.theta_min, path.theta_max), theta_dot_bounds=theta_dot_bounds,
        theta_ddot_bounds=theta_ddot_bounds, gamma_bounds=(-0.05, 0.05),
        theta_final=path.theta_max,
        weights_joint_velocity=(weights.joint_velocity,) * n if weights.joint_velocity else (),
        weights_posture=(weights.posture,) * n if weights.posture else (),
        posture=tuple(posture) if weights.posture else ())


def run_closed_loop(duration_s: float, path: Path3D | None = None, solver: str = "rti",
                   settings: OcpSettings | None = None, direction: ForceDirection | None = None,
                   admittance: Admittance | None = None, surface: Ball | Table | None = None,
                   environment: EnvironmentConfig | None = None) -> dict[str, np.ndarray]:
    """The closed loop from rest on the path's start (q0 by inverse kinematics towards
    POSTURE_RAD) for ``duration_s`` [s]; ``direction`` (default the path's normal),
    ``admittance`` (default none), ``surface`` and its ``environment`` law (default free
    space): lwr7/log.py's fields (t, q, v, y, f_contact) at the
    period, plus ``theta`` (T,) of the controller's timing law, ``diagnostics`` (T, 9) of
    ControllerBase (solve_time, ..., fallbacks), ``u`` (T, n) [N m], ``path_error``
    ||y - p~(theta, gamma)|| (T,) [m] (4.41e), ``gamma`` (T,) [m], ``f_exerted`` (T,) the
    force along d [N] (4.23) and ``margin`` (T, n), each joint's distance to its nearer
    position limit [rad]."""
    path = issue17_helix() if path is None else path
    robot = Lwr7Model()
    q0 = robot.inverse_kinematics(path.position(path.theta_min), POSTURE_RAD)
    s = free_space_settings(robot, path) if settings is None else settings
    direction = ForceDirection(path, "normal") if direction is None else direction
    ocp = PathFollowingOcp(robot, direction, s, admittance)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", Lwr7Station(surface, environment, q0=q0))
    nmpc = builder.AddNamedSystem("nmpc", NmpcController(ocp, solver,
                                                         initial_theta=path.theta_min))
    builder.Connect(station.GetOutputPort("state"), nmpc.GetInputPort("estimated_state"))
    builder.Connect(station.GetOutputPort("contact_force"),
                    nmpc.GetInputPort("measured_force"))
    builder.Connect(nmpc.GetOutputPort("u"), station.GetInputPort("u"))
    loggers = add_lwr7_loggers(builder, station, s.period_s)
    extra = {name: LogVectorOutput(nmpc.GetOutputPort(name), builder, s.period_s)
             for name in ("reference", "diagnostics", "u")}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration_s)
    context = simulator.get_context()
    # Rows k = 0..K-1 at t_k, as simulate.py's collect_log: the physical signals at t_k, the
    # controller's latched at t_k (a logger publishes before the updates at t_k: row k + 1).
    log = {k: v[:-1] for k, v in collect_lwr7_log(loggers, context, robot.nq).items()}
    sinks = {k: v.FindLog(context).data().T[1:].copy() for k, v in extra.items()}
    log["theta"], log["gamma"] = sinks["reference"][:, 0], sinks["reference"][:, 2]
    log["diagnostics"] = sinks["diagnostics"]
    log["u"] = sinks["u"]
    log["path_error"] = np.linalg.norm(
        log["y"] - direction.updated_path(log["theta"], log["gamma"]), axis=1)
    log["f_exerted"] = -np.sum(direction(log["theta"]) * log["f_contact"], axis=1)
    log["margin"] = robot.limits.position_margin(log["q"])
    return log


def diagnostic(log: dict[str, np.ndarray], name: str) -> np.ndarray:
    """One column of the logged ControllerBase diagnostics (DIAGNOSTICS)."""
    return log["diagnostics"][:, DIAGNOSTICS.index(name)]


#: task -> (desired force F_d [N], surface stiffness k_e [N/m]); None: free space
TASKS = {"helix": None, "table": (10.0, 5000.0), "ball": (5.0, 1000.0)}


def task(name: str, robot: Lwr7Model) -> dict:
    """run_closed_loop's keyword arguments for one of TASKS: path, settings and, in contact,
    the direction into the material (sign -1 on the surface frame's outward axis), the
    zero-stiffness admittance (m = 1 kg, b = 2 zeta sqrt(k_e m), zeta = 3.25, Table C.2),
    the surface and its spring law (3.9)."""
    from dataclasses import replace

    from mpfc_drake.admittance import damping_from_ratio
    from mpfc_drake.lwr7.paths import (
        issue17_ball,
        issue17_ball_circle,
        issue17_table,
        issue17_table_line,
    )

    if name not in TASKS:
        raise ValueError(f"task: must be one of {', '.join(TASKS)}, got {name!r}")
    if TASKS[name] is None:
        path = issue17_helix()
        return {"path": path, "settings": free_space_settings(robot, path)}
    force, k = TASKS[name]
    if name == "table":
        path, surface, axis = issue17_table_line(), issue17_table(), "binormal"
    else:
        path, surface, axis = issue17_ball_circle(), issue17_ball(), "normal"
    return {"path": path,
            "settings": replace(free_space_settings(robot, path), gamma_bounds=(-0.02, 0.02)),
            "direction": ForceDirection(path, axis, sign=-1.0),
            "admittance": Admittance.zero_stiffness(1.0, damping_from_ratio(3.25, k, 1.0),
                                                    force),
            "surface": surface, "environment": EnvironmentConfig(kind="spring", stiffness=k)}
