"""The seven-joint KUKA LWR IV (models/lwr4.urdf): Pinocchio model, Drake plant, joint limits.

One URDF feeds Drake's MultibodyPlant (the simulated robot, robot.add_robot) and Pinocchio
(:class:`Lwr7Model`: the FRI's gravity torque g(q), the tool point, inverse kinematics, and the
kinematic tree that arm/dynamics.py turns into CasADi expressions).

Coordinates: the robot's base frame (``lwr_link_0``, welded to Drake's world at the identity),
x forward, z up, metres; angles in rad, torques in N m. The tool point ``tool_tip`` lies
``tool_length`` metres beyond the flange along link 7's z axis.

Joint limits: KUKA's LWR IV manual values as collected in CentroEPiaggio/kuka-lwr,
``lwr_description/model/kuka_lwr.urdf.xacro`` at commit
464d48c000bb0cf79ebf2073d73e42dfb6a7b17b: position +-170, 120, 170,
120, 170, 120, 170 deg; velocity 110, 110, 128, 128, 204, 184, 184 deg/s; effort 176, 176,
100, 100, 100, 38, 38 N m. They are written once, in models/make_urdf.py's table, into the
URDF's ``<limit>`` tags; :class:`JointLimits` reads them from there (one source of truth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from mpfc_drake.config import ConfigError
from mpfc_drake.robot import FULL_URDF, SEVEN_JOINT_ARM, PinocchioArm

# The limits' source: CentroEPiaggio/kuka-lwr lwr_description/model/kuka_lwr.urdf.xacro
# @ 464d48c000bb0cf79ebf2073d73e42dfb6a7b17b (KUKA LWR IV manual values).
JOINTS = SEVEN_JOINT_ARM.active_joints

#: The documented posture [rad] that inverse kinematics pulls the redundant joints towards
#: (null-space gradient): the elbow up and bent (q4 = 1.6), the forearm reaching forward and
#: down over the workspace in front of the robot (q2 = -0.5, q6 = -1.0: the flange pointing
#: roughly down), joints 1, 3, 5, 7 at the middle of their range. Every issue-17 path is
#: reachable near it (tests/test_lwr7_paths.py).
POSTURE_RAD = np.array([0.0, -0.5, 0.0, 1.6, 0.0, -1.0, 0.0])


@dataclass(frozen=True)
class JointLimits:
    """The joint limits of the arm, one entry a joint, as the URDF states them.

    lower_rad, upper_rad: joint position bounds [rad]; velocity_rad_per_s: |q'| bound;
    effort_N_m: |tau| bound of the commanded torque (the FRI adds g(q) on top, SPEC 1).
    """

    names: tuple[str, ...]
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_per_s: np.ndarray
    effort_N_m: np.ndarray

    @classmethod
    def from_model(cls, model: pin.Model) -> JointLimits:
        names = tuple(model.names[i] for i in range(1, model.njoints))
        return cls(names, model.lowerPositionLimit.copy(), model.upperPositionLimit.copy(),
                   model.velocityLimit.copy(), model.effortLimit.copy())

    def position_margin(self, q: np.ndarray) -> np.ndarray:
        """Distance [rad] of each joint of q (..., n) to its nearer position limit (< 0:
        outside)."""
        q = np.asarray(q, dtype=float)
        return np.minimum(q - self.lower_rad, self.upper_rad - q)

    def table(self) -> str:
        """The limits as a text table in the manual's units (deg, deg/s, N m)."""
        rows = ["joint          position [deg]   velocity [deg/s]   effort [N m]"]
        for i, name in enumerate(self.names):
            rows.append(f"{name:<14} {math.degrees(self.lower_rad[i]):7.1f} .. "
                        f"{math.degrees(self.upper_rad[i]):5.1f}   "
                        f"{math.degrees(self.velocity_rad_per_s[i]):10.1f}   "
                        f"{self.effort_N_m[i]:12.1f}")
        return "\n".join(rows)


def exclude_self_collisions(plant: MultibodyPlant, scene_graph) -> int:
    """Filter the contacts among the plant's own collision geometries (returns how many
    geometries): the arm's contact is the environment block's surface law, and the URDF's
    primitives (a 0.19 m cylinder on link 5, the flange disc of link 7) overlap where the LWR
    IV's links do not, from |q_6| of about 1.39 rad on, inside its 2.09 rad range. Left in,
    that penalty contact gives joint 6 a torque no model of the arm knows (41 N on the
    flange, 2 N m on a 3.5e-3 kg m^2 joint)."""
    ids = [g for i in range(plant.num_bodies())
           for g in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i)))]
    if ids:
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))
    return len(ids)


class Lwr7Model(PinocchioArm):
    """Pinocchio model of a serial revolute arm from a URDF (default: the seven-joint LWR IV),
    with the tool point ``tool_tip`` in the base frame.

    The model keeps gravity (-9.81 m/s^2 along the base's z): :meth:`gravity` is the torque the
    FRI adds to the commanded torque (SPEC 1, Fig. 5.14). The controller's model has no gravity
    term (arm/dynamics.py ignores ``model.gravity``).
    """

    def __init__(self, tool_length: float = 0.0, urdf: Path = FULL_URDF):
        super().__init__(urdf, tool_length)
        self.limits = JointLimits.from_model(self.model)

    # -- kinematics --------------------------------------------------------------------------
    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """y = h(q) (5.2b): the tool point in the base frame [m], shape (3,)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(self.model, self.data, self.tool_frame).translation.copy()

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """dh/dq (3, n): the linear rows of the tool frame's Jacobian in the base frame."""
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float),
                                     self.tool_frame, pin.LOCAL_WORLD_ALIGNED)
        return J[:3, :].copy()

    def tool_position_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(h(q), dh/dq) at once: the Jacobian's pass computes the joint placements, so the
        tool point needs only the frame's placement after it (one kinematics pass)."""
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float),
                                     self.tool_frame, pin.LOCAL_WORLD_ALIGNED)[:3, :].copy()
        y = pin.updateFramePlacement(self.model, self.data, self.tool_frame).translation
        return y.copy(), J

    # -- inverse kinematics -----------------------------------------------------------------
    def inverse_kinematics(self, target: np.ndarray, q_seed: np.ndarray,
                           posture: np.ndarray | None = POSTURE_RAD, posture_gain: float = 0.5,
                           iterations: int = 100, tolerance_m: float = 1e-10) -> np.ndarray:
        """q with h(q) = target inside the joint position limits, from q_seed.

        Damped least squares on the position error, J^+ = J^T (J J^T + mu I)^-1, plus the
        null-space step (I - J^+ J) k (posture - q) that resolves the redundancy (4 of the 7
        joints: the tool's orientation is free) towards ``posture``; each step is clipped to
        the limits. Raises ConfigError when the target is not reached to ``tolerance_m``.
        """
        target = np.asarray(target, dtype=float)
        lo, hi = self.limits.lower_rad, self.limits.upper_rad
        q = np.clip(np.asarray(q_seed, dtype=float), lo, hi)
        eye = np.eye(self.nq)
        for k in range(iterations + 10):
            e = target - self.tool_position(q)
            J = self.tool_jacobian(q)
            J_pinv = J.T @ np.linalg.inv(J @ J.T + 1e-9 * np.eye(3))
            dq = J_pinv @ e
            if posture is not None and k < iterations:  # the last 10: position only
                dq += (eye - J_pinv @ J) @ (posture_gain * (posture - q))
            q = np.clip(q + dq, lo, hi)
            if np.linalg.norm(e) < 0.1 * tolerance_m and np.linalg.norm(dq) < 1e-6:
                break
        error = float(np.linalg.norm(target - self.tool_position(q)))
        if error > tolerance_m:
            raise ConfigError(f"path: point {np.round(target, 4).tolist()} is not reachable "
                              f"inside the joint limits (inverse kinematics: {error:.1e} m off)")
        return q
