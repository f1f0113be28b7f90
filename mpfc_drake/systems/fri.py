"""The Fast Research Interface's gravity compensation (SPEC section 1, Fig. 5.14)."""

from __future__ import annotations

from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder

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


class FriGravityCompensationDiagram(Diagram):
    """The same block in compiled code, for the station: Drake's InverseDynamics
    in gravity-compensation mode gives g(q) of ``plant`` and an Adder forms tau = u + g(q)
    (5.1), so no Python runs at the integrator's stages. Ports as FriGravityCompensation."""

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        builder = DiagramBuilder()
        gravity = builder.AddNamedSystem("gravity", InverseDynamics(
            plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        adder = builder.AddNamedSystem("u_plus_g", Adder(2, plant.num_actuated_dofs()))
        builder.ExportInput(adder.get_input_port(0), "u")
        builder.ExportInput(gravity.get_input_port_estimated_state(), "state")
        builder.Connect(gravity.get_output_port_generalized_force(), adder.get_input_port(1))
        builder.ExportOutput(adder.get_output_port(), "tau")
        builder.BuildInto(self)


def compensate_gravity_exactly(plant: MultibodyPlant, instance: ModelInstanceIndex) -> None:
    """The FRI's gravity compensation when its g(q) is the plant's own model, for a plant
    not yet finalized: tau = u + g(q) (5.1) cancels the plant's gravity torque -g(q)
    exactly, so the arm is simulated without gravity and its actuation is u. The same
    dynamics as FriGravityCompensationDiagram to round-off (tests/test_station.py), without
    an inverse-dynamics evaluation at every integrator stage (4-5 us a stage)."""
    plant.gravity_field().set_enabled(instance, False)
