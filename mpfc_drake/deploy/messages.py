"""The LCM messages between the station and the controller, and their mapping to the arm.

- ``IIWA_STATUS`` (lcmt_iiwa_status), every period from the station: ``utime`` the robot's
  clock t_k [us]; ``joint_position_measured`` q; ``joint_velocity_estimated`` the station's
  velocity estimate v_est (Sec. 5.2.1; the FRI reports positions only, the driver
  differentiates); ``joint_torque_commanded`` the u the station applied (without g(q));
  ``joint_torque_measured`` u + g(q) (5.1); ``joint_torque_external`` J(q)^T f, the
  contact's joint torque. Always the LWR's seven joints: the planar configuration's
  joints 2 and 4 carry its q, the others are 0 (locked at the planar posture).
- ``FORCE_TORQUE`` (lcmt_force_torque), published just before each status: the force
  sensor's sample (its delay and noise, Remark 5.1) [N], base frame; ``timestamp`` t_k
  [us]. The planar path plane's (y1, y2) are the base's (x, z) (robot.py).
- ``IIWA_COMMAND`` (lcmt_iiwa_command) from the controller: ``utime`` echoes the status it
  answers; ``joint_torque`` u (seven joints; torque-only control, ``num_joints`` 0), to
  which the station (as the FRI) adds g(q).
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_force_torque, lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import BasicVector, Context, LeafSystem
from pydrake.systems.lcm import SerializerInterface

from mpfc_drake.deploy.arm import LWR_JOINTS, DeployArm

STATUS_CHANNEL = "IIWA_STATUS"
COMMAND_CHANNEL = "IIWA_COMMAND"
FORCE_CHANNEL = "FORCE_TORQUE"
#: Microseconds in a second (the messages' utime unit).
US_PER_S = 1_000_000


def utime(t_s: float) -> int:
    """t [s] as a message's integer microseconds."""
    return int(round(t_s * US_PER_S))


def selection(arm: DeployArm) -> np.ndarray:
    """S (n x 7): the arm's joints among the LWR's seven (q_arm = S q_lwr)."""
    s = np.zeros((arm.n, LWR_JOINTS))
    s[np.arange(arm.n), list(arm.joints)] = 1.0
    return s


def force_selection(arm: DeployArm) -> np.ndarray:
    """P (m x 3): the arm's force components among the base frame's (x, y, z)."""
    p = np.zeros((arm.m, 3))
    p[np.arange(arm.m), list(arm.force_axes)] = 1.0
    return p


def encode_status(arm: DeployArm, t_s: float, q, v_est, u_applied, tau_measured,
                  tau_external) -> lcmt_iiwa_status:
    """The status of the module docstring, from the arm's n-joint vectors."""
    s = selection(arm)
    msg = lcmt_iiwa_status()
    msg.utime = utime(t_s)
    msg.num_joints = LWR_JOINTS
    msg.joint_position_measured = (s.T @ q).tolist()
    msg.joint_velocity_estimated = (s.T @ v_est).tolist()
    msg.joint_position_commanded = msg.joint_position_measured
    msg.joint_position_ipo = [0.0] * LWR_JOINTS
    msg.joint_torque_commanded = (s.T @ u_applied).tolist()
    msg.joint_torque_measured = (s.T @ tau_measured).tolist()
    msg.joint_torque_external = (s.T @ tau_external).tolist()
    return msg


def encode_force(arm: DeployArm, t_s: float, f) -> lcmt_force_torque:
    """The force sensor's sample f [N] (arm's m components) as lcmt_force_torque."""
    msg = lcmt_force_torque()
    msg.timestamp = utime(t_s)
    msg.fx, msg.fy, msg.fz = (force_selection(arm).T @ np.asarray(f, float)).tolist()
    msg.tx = msg.ty = msg.tz = 0.0  # a point contact at the tool: no moment about it
    return msg


def decode_command(arm: DeployArm, msg: lcmt_iiwa_command) -> np.ndarray | None:
    """u [N m] (n,) of a torque command, or None if it is not one for seven joints or
    holds non-finite values (such a command is refused, as the FRI refuses it)."""
    if msg.num_torques != LWR_JOINTS or len(msg.joint_torque) != LWR_JOINTS:
        return None
    u = selection(arm) @ np.asarray(msg.joint_torque, dtype=float)
    return u if np.all(np.isfinite(u)) else None


#: The force sample as the controller's subscriber holds it: (timestamp [s], fx, fy, fz [N]).
FORCE_SAMPLE_SIZE = 4


class ForceSampleSerializer(SerializerInterface):
    """lcmt_force_torque held as a BasicVector (timestamp [s], fx, fy, fz [N]), zeros before
    a message: a message held as a Python object is deep-copied at each of the subscriber's
    updates and output evaluations (39 us a copy), a vector is copied in C++."""

    def __init__(self):
        SerializerInterface.__init__(self)

    def CreateDefaultValue(self) -> AbstractValue:
        return AbstractValue.Make(BasicVector(np.zeros(FORCE_SAMPLE_SIZE)))

    def Deserialize(self, buffer: bytes, abstract_value: AbstractValue) -> None:
        msg = lcmt_force_torque.decode(buffer)
        abstract_value.get_mutable_value().SetFromVector(
            [msg.timestamp / US_PER_S, msg.fx, msg.fy, msg.fz])

    def Serialize(self, abstract_value: AbstractValue) -> bytes:
        t_s, fx, fy, fz = abstract_value.get_value().get_value()
        msg = lcmt_force_torque()
        msg.timestamp = utime(t_s)
        msg.fx, msg.fy, msg.fz = fx, fy, fz
        return msg.encode()


class ForceTorqueDecoder(LeafSystem):
    """The measured force of a force sample (ForceSampleSerializer's vector).

    .. pydrake_system::

        name: ForceTorqueDecoder
        input_ports:
        - force_sample
        output_ports:
        - measured_force
        - timestamp

    measured_force: P (fx, fy, fz) [N], the arm's m components (force_selection);
    timestamp: the message's sample time [s]. Zeros before a message has arrived.
    """

    def __init__(self, arm: DeployArm):
        super().__init__()
        self._p = force_selection(arm)
        self.DeclareAbstractInputPort("force_sample",
                                      Value(BasicVector(np.zeros(FORCE_SAMPLE_SIZE))))
        self.DeclareVectorOutputPort("measured_force", arm.m, self._calc_force)
        self.DeclareVectorOutputPort("timestamp", 1, self._calc_time)

    def _sample(self, context: Context) -> np.ndarray:
        return self.get_input_port(0).Eval(context).get_value()

    def _calc_force(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._p @ self._sample(context)[1:])

    def _calc_time(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._sample(context)[:1])
