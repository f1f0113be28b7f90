"""The Fast Research Interface's gravity compensation (SPEC section 1, Fig. 5.14)."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.robot import RobotModel


class FriGravityCompensation(LeafSystem):
    """Adds the gravity torque to the commanded torque, as the KUKA FRI does.

    .. pydrake_system::

        name: FriGravityCompensation
        input_ports:
        - u
        - state
        output_ports:
        - tau

    tau = u + g(q), with g(q) of (5.1) from the same URDF as the plant, so the controller
    commands u and its model has no gravity term.
    """

    def __init__(self, robot: RobotModel):
        super().__init__()
        self._robot = robot
        self.DeclareVectorInputPort("u", 2)
        self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorOutputPort("tau", 2, self._calc_tau)

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        u = self.get_input_port(0).Eval(context)
        q = self.get_input_port(1).Eval(context)[:2]
        output.SetFromVector(u + self._robot.gravity(q))
