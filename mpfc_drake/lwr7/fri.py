"""The Fast Research Interface's gravity compensation for an n-joint arm (SPEC 1, Fig. 5.14)."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.lwr7.robot import Lwr7Model


class FriGravityCompensation(LeafSystem):
    """Adds the gravity torque to the commanded torque, as the KUKA FRI does.

    .. pydrake_system::

        name: FriGravityCompensation
        input_ports:
        - u
        - state
        output_ports:
        - tau

    tau = u + g(q) [N m] (n,), g of (5.1) from Pinocchio on the plant's own URDF
    (Lwr7Model.gravity), so the controller commands u and its model has no gravity term.
    state: the plant's (q, q') (2n).
    """

    def __init__(self, robot: Lwr7Model):
        super().__init__()
        self._robot = robot
        n = robot.nq
        self.DeclareVectorInputPort("u", n)
        self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("tau", n, self._calc_tau)

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        u = self.get_input_port(0).Eval(context)
        q = self.get_input_port(1).Eval(context)[: self._robot.nq]
        output.SetFromVector(u + self._robot.gravity(q))
