"""Viscous plus Coulomb joint friction of the simulated arm (tau_F of 5.1)."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.robot import JointFriction


class JointFrictionSystem(LeafSystem):
    """Joint friction torque applied to the plant.

    .. pydrake_system::

        name: JointFrictionSystem
        input_ports:
        - state
        output_ports:
        - tau_friction

    tau_friction = -tau_F(v) = -(b v + f_c tanh(v / v_s)) (n), Coulomb smoothed so the
    simulation stays well posed; state = (q, q') (2n), n the friction's joints.
    """

    def __init__(self, friction: JointFriction):
        super().__init__()
        self._friction = friction
        self._n = n = len(friction.viscous)
        self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("tau_friction", n, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        v = self.get_input_port(0).Eval(context)[self._n:]
        output.SetFromVector(-self._friction.torque(v))
