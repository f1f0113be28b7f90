"""The KUKA LWR IV with a set of active joints (:class:`Arm`): the thesis's planar
configuration (joints 2 and 4 actuated, the others fixed at 0, Sec. 5.1.1) or all seven.

One URDF an arm (models/lwr4_planar.urdf, models/lwr4.urdf, both written by
models/make_urdf.py from one table) feeds both Drake's MultibodyPlant (the simulated robot,
:func:`add_robot`) and Pinocchio (the controller's fast model with exact derivatives:
:class:`RobotModel` for the planar arm, lwr7.robot.Lwr7Model for the seven joints).

Path-plane coordinates (the convention of every path and log): the origin is on joint 2's
axis; y1 is the base's x axis (horizontal), y2 the base's z axis (vertical, up). The arm
moves in the base's x-z plane. Angles in rad, lengths in m, torques in N m.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex

from mpfc_drake import MODELS_DIR
from mpfc_drake.arm.friction import JointFriction  # noqa: F401 (robot.JointFriction too)
from mpfc_drake.config import ConfigError
from mpfc_drake.config.schema import ARM_JOINTS

PLANAR_URDF = MODELS_DIR / "lwr4_planar.urdf"
FULL_URDF = MODELS_DIR / "lwr4.urdf"
BASE_LINK = "lwr_link_0"
TOOL_LINK = "tool"
TOOL_FRAME = "tool_tip"


def joint_names(arm: str) -> tuple[str, ...]:
    """The URDF names of the active joints of the scenario's ``arm`` (config ARM_JOINTS)."""
    return tuple(f"lwr_joint_{i}" for i in ARM_JOINTS[arm])


ACTUATED_JOINTS = joint_names("planar")
GRAVITY = 9.81  # [m/s^2]


@dataclass(frozen=True)
class Arm:
    """The LWR IV with its ``active_joints`` actuated and the others fixed at 0 (Sec. 5.1.1),
    as the station simulates it.

    name: the scenario's ``arm``; urdf: its model; task_dimension: the size of the tool
    point and of the contact force [1] (2: the path plane, 3: the base frame);
    merge_welded: the simulated plant's welded links merged into one body a joint
    (mpfc_drake.merged_robot: the planar arm's ten bodies on two joints);
    fri_block: the FRI's tau = u + g(q) (5.1) as a block before the plant (its g(q) Drake's
    InverseDynamics), instead of the plant's gravity switched off (the same dynamics to
    round-off, systems.fri)."""

    name: str
    urdf: Path
    active_joints: tuple[str, ...]
    task_dimension: int
    merge_welded: bool
    fri_block: bool


PLANAR_ARM = Arm("planar", PLANAR_URDF, ACTUATED_JOINTS, 2, merge_welded=True, fri_block=False)
SEVEN_JOINT_ARM = Arm("lwr7", FULL_URDF, joint_names("lwr7"), 3,
                      merge_welded=False, fri_block=True)
#: The scenario's ``arm`` -> the arm.
ARMS = {arm.name: arm for arm in (PLANAR_ARM, SEVEN_JOINT_ARM)}


def add_robot(plant: MultibodyPlant, tool_length: float = 0.0, collision: bool = True,
              merge_welded: bool = False, urdf: Path = PLANAR_URDF) -> ModelInstanceIndex:
    """Parse the LWR IV of ``urdf`` (default: the planar one; an :class:`Arm`'s) into
    ``plant``, weld its base to the world at the identity, and add the frame ``tool_tip``
    ``tool_length`` metres beyond the flange along the tool's z axis.
    ``collision=False``: without the URDF's collision geometry (visual only), so that a
    continuous plant runs no geometry query at each derivative evaluation.
    ``merge_welded=True`` (with ``collision=False``): the welded links merged into one body
    per joint, the same dynamics at less cost per evaluation (mpfc_drake.merged_robot); each
    link is then a frame of its name."""
    if collision and merge_welded:
        raise ValueError("add_robot: merge_welded needs collision=False")
    if collision:
        (instance,) = Parser(plant).AddModels(str(urdf))
    else:
        text = re.sub(r"<collision\b.*?</collision>", "", Path(urdf).read_text(), flags=re.S)
        if merge_welded:
            from mpfc_drake.merged_robot import add_merged_robot

            instance = add_merged_robot(plant, text, BASE_LINK)
        else:
            (instance,) = Parser(plant).AddModelsFromString(text, "urdf")
    if not merge_welded:
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_LINK, instance))
    plant.AddFrame(FixedOffsetFrame(TOOL_FRAME, plant.GetFrameByName(TOOL_LINK, instance),
                                    RigidTransform([0.0, 0.0, tool_length])))
    return instance


class PinocchioArm:
    """Pinocchio model of the LWR IV of ``urdf`` with the frame ``tool_tip`` ``tool_length``
    [m] beyond the flange: M(q) and g(q) of (5.1). ``with_gravity=False``: the model's
    gravity is zero (the controller's: the FRI adds g(q) to the commanded torque)."""

    def __init__(self, urdf: Path, tool_length: float = 0.0, with_gravity: bool = True):
        self.urdf = Path(urdf)
        self.tool_length = float(tool_length)
        self.model = pin.buildModelFromUrdf(str(self.urdf))
        self.model.gravity = (pin.Motion(np.array([0.0, 0.0, -GRAVITY, 0.0, 0.0, 0.0]))
                              if with_gravity else pin.Motion.Zero())
        parent = self.model.frames[self.model.getFrameId(TOOL_LINK)]
        placement = parent.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, tool_length]))
        self.tool_frame = self.model.addFrame(
            pin.Frame(TOOL_FRAME, parent.parentJoint, placement, pin.FrameType.OP_FRAME))
        self.data = self.model.createData()
        self.nq = self.model.nq
        self._lower = np.tril_indices(self.nq, -1)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg m^2] of (5.1), by CRBA (Pinocchio fills the upper triangle)."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float)).copy()
        M[self._lower] = M.T[self._lower]
        return M

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N m] of (5.1): what the FRI adds to the commanded torque."""
        return pin.computeGeneralizedGravity(self.model, self.data,
                                             np.asarray(q, dtype=float)).copy()


class RobotModel(PinocchioArm):
    """Pinocchio model of the planar arm, with the tool point in path-plane coordinates.

    ``with_gravity=False`` gives the controller's model: the Fast Research Interface adds
    g(q) to the commanded torque, so the controller's dynamics have no gravity term.
    """

    def __init__(self, tool_length: float = 0.0, with_gravity: bool = True):
        super().__init__(PLANAR_URDF, tool_length, with_gravity)
        if self.nq != 2:
            raise ConfigError(f"robot: the planar URDF must have 2 joints, has {self.nq}")
        self.q_limit = self.model.upperPositionLimit.copy()
        self.effort_limit = self.model.effortLimit.copy()
        # The path plane's origin: joint 2's axis (its joint frame at q = 0).
        pin.forwardKinematics(self.model, self.data, np.zeros(2))
        self.origin = self.data.oMi[1].translation.copy()
        j4 = self.data.oMi[2].translation
        pin.updateFramePlacements(self.model, self.data)
        tip = self.data.oMf[self.tool_frame].translation
        self.l1 = float(np.linalg.norm(j4 - self.origin))
        self.l2 = float(np.linalg.norm(tip - j4))
        self._closed_form: PlanarToolKinematics | None = None  # closed_form, built on use

    # -- kinematics (5.2b, 5.3) ------------------------------------------------------------
    @property
    def closed_form(self) -> PlanarToolKinematics:
        """The tool kinematics in closed form (PlanarToolKinematics), identified from this
        model and checked against it once, on first use: the one instance the environment,
        the OCP's arm model and the NMPC block share."""
        if self._closed_form is None:
            self._closed_form = PlanarToolKinematics(self)
        return self._closed_form

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """y = h(q): the tool point in path-plane coordinates [m] (5.2b)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        p = pin.updateFramePlacement(self.model, self.data, self.tool_frame).translation
        return np.array([p[0] - self.origin[0], p[2] - self.origin[2]])

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """dy/dq (2 x 2), the planar rows of the analytical Jacobian."""
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float),
                                     self.tool_frame, pin.LOCAL_WORLD_ALIGNED)
        return J[[0, 2], :]

    def inverse_kinematics(self, y: np.ndarray, elbow: float = 1.0) -> np.ndarray:
        """q with h(q) = y and sign(q4) = elbow (the other branch if that one is out of
        bounds): the two-link elbow angle for a start, then Newton on h."""
        y = np.asarray(y, dtype=float)
        r2 = float(y @ y)
        c = (r2 - self.l1**2 - self.l2**2) / (2 * self.l1 * self.l2)
        if not -1.0 <= c <= 1.0:
            raise ConfigError(f"path: point {np.round(y, 4).tolist()} is out of the arm's "
                              f"reach [{abs(self.l1 - self.l2):.3f}, {self.l1 + self.l2:.3f}] m")
        for s4 in (elbow, -elbow):
            q4 = s4 * math.acos(c)
            # With q4 fixed, q2 rotates the tip about joint 2 (counter-clockwise in (y1, y2)
            # for positive q2, joint 2's axis being -y): the angle from h(0, q4) to y.
            a = self.tool_position(np.array([0.0, q4]))
            q2 = math.atan2(a[0] * y[1] - a[1] * y[0], a @ y)
            q = self._newton(np.array([q2, q4]), y)
            if q is not None and np.all(np.abs(q) <= self.q_limit):
                return q
        raise ConfigError(f"path: no joint solution within the joint limits reaches "
                          f"{np.round(y, 4).tolist()}")

    def _newton(self, q, y, iterations: int = 50):
        for _ in range(iterations):
            r = self.tool_position(q) - y
            if np.linalg.norm(r) < 1e-13:
                return q
            J = self.tool_jacobian(q)
            if abs(np.linalg.det(J)) < 1e-9:
                return None
            q = q - np.linalg.solve(J, r)
        return q if np.linalg.norm(self.tool_position(q) - y) < 1e-10 else None

    # -- dynamics (5.2a) ----------------------------------------------------------------
    def acceleration(self, q, v, tau) -> np.ndarray:
        """q'' = M^-1 (tau - C v - g) (5.2a), by the articulated-body algorithm."""
        return pin.aba(self.model, self.data, q, v, tau)

    def acceleration_derivatives(self, q, v, tau):
        """(dq''/dq, dq''/dv, dq''/dtau = M^-1): Pinocchio's analytical ABA derivatives."""
        pin.computeABADerivatives(self.model, self.data, q, v, tau)
        Minv = self.data.Minv.copy()  # Pinocchio fills the upper triangle
        Minv[self._lower] = Minv.T[self._lower]
        return self.data.ddq.copy(), self.data.ddq_dq.copy(), self.data.ddq_dv.copy(), Minv


class PlanarToolKinematics:
    """y = h(q) (5.2b) and J = dy/dq of the two-joint planar arm in closed form:
    y = R(s2 q2) (a + R(s4 q4) b), with a (joint 2 to joint 4) and b (joint 4 to the tool
    point) [m] at q = 0 and s2, s4 = +-1 the joints' senses in the path plane, all read from
    the RobotModel (Pinocchio, the URDF) and checked against it to 1e-12 m at sample q. The
    one identification of this geometry: the environment evaluates it in scalar arithmetic,
    the OCP's closed form (ocp/arm_model.py) builds its CasADi expressions from a, b, s2, s4.
    """

    def __init__(self, robot: RobotModel):
        y00 = robot.tool_position(np.zeros(2))
        y0pi = robot.tool_position(np.array([0.0, math.pi]))
        self.a = 0.5 * (y00 + y0pi)  # joint 4's position at q = 0
        self.b = 0.5 * (y00 - y0pi)  # tool point relative to joint 4 at q = 0
        # At q = 0, dy/dq_i = s_i R(pi/2) (y - joint i).
        J = robot.tool_jacobian(np.zeros(2))
        rot90 = np.array([[0.0, -1.0], [1.0, 0.0]])
        self.s2 = float(np.sign((rot90 @ y00) @ J[:, 0]))
        self.s4 = float(np.sign((rot90 @ self.b) @ J[:, 1]))
        self._ab = (float(self.a[0]), float(self.a[1]), float(self.b[0]), float(self.b[1]))
        for q in np.random.default_rng(0).uniform(-2.0, 2.0, (4, 2)):
            y, Jq = self.position_jacobian(q)
            if (np.abs(y - robot.tool_position(q)).max() > 1e-12
                    or np.abs(Jq - robot.tool_jacobian(q)).max() > 1e-12):
                raise ValueError("robot: the tool kinematics is not that of a planar two-joint "
                                 "arm (PlanarToolKinematics)")

    def position_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(y [m], J [m/rad]) at q [rad]."""
        yj = np.array(self.scalar(float(q[0]), float(q[1])))  # one array: y, then J's rows
        return yj[:2], yj[2:].reshape(2, 2)

    def scalar(self, q1: float, q2: float) -> tuple[float, ...]:
        """(y1, y2, J11, J12, J21, J22); d(R(phi) w)/dphi = R(pi/2) R(phi) w."""
        s1, s2 = self.s2, self.s4
        a1, a2, b1, b2 = self._ab
        phi1, phi2 = s1 * q1, s1 * q1 + s2 * q2
        c1, n1 = math.cos(phi1), math.sin(phi1)
        c2, n2 = math.cos(phi2), math.sin(phi2)
        w1, w2 = c1 * a1 - n1 * a2, n1 * a1 + c1 * a2  # R(s2 q2) a
        u1, u2 = c2 * b1 - n2 * b2, n2 * b1 + c2 * b2  # R(s2 q2 + s4 q4) b
        return w1 + u1, w2 + u2, -s1 * (w2 + u2), -s2 * u2, s1 * (w1 + u1), s2 * u1
