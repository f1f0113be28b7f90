"""The transport delay's compensation: the state the arm will have when the command acts.

Over the FRI (and over LCM) the command u_k computed from the status of t_k acts from
t_{k+1}, while the OCP (4.41) takes its x_0 as the state the first input acts on. Fed the
raw status, the NMPC plans from a state one period old: measured on circle_force, one
period of delay alone takes |q'| to 1.25 times its bound, and the seven-joint arm on
lwr7_table_binormal to 18 times (docs/deployment.md). The predictor moves the measurement
forward by that period with the controller's own model, under the command the arm is
executing meanwhile (a Smith predictor; the forward simulation of Sec. 2.3.2, here for the
actuation instead of the force sensor).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem


class TransportDelayPredictor(LeafSystem):
    """x^_{k+1} = F(x_k, u_{k-1}, J(q_k)^T f_k): one period of the NMPC's own arm model.

    .. pydrake_system::

        name: TransportDelayPredictor
        input_ports:
        - estimated_state
        - measured_force
        - u_applied
        output_ports:
        - predicted_state

    estimated_state (q_k, v_est_k) (2n) [rad, rad/s]; measured_force f_k (m) [N], the force
    on the tool; u_applied (n) [N m], the command acting on [t_k, t_{k+1}) as the robot
    reports it (the status's joint_torque_commanded: u_{k-1}, or an older command the
    station held when u_{k-1} came late); predicted_state (2n): the arm's state
    at t_{k+1} by the OCP's RK4 step of (5.2a) (without g(q), which the FRI adds), the
    measured contact torque held. Direct feedthrough from every input.
    """

    def __init__(self, controller):
        super().__init__()
        ocp = controller.ocp
        self._ocp = ocp
        self._n = n = ocp.layout.n
        self._x = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._f = self.DeclareVectorInputPort("measured_force", ocp.layout.m)
        self._u = self.DeclareVectorInputPort("u_applied", n)
        self.DeclareVectorOutputPort("predicted_state", 2 * n, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        n = self._n
        x = self._x.Eval(context)
        q = x[:n]
        f = np.nan_to_num(self._f.Eval(context))
        tau_ext = self._ocp.robot.tool_jacobian(q).T @ f  # J^T f of (5.2a)
        xr = np.concatenate([x, [0.0, 0.0]])  # (q, q', theta, theta'): theta unused here
        w = np.concatenate([self._u.Eval(context), [0.0]])
        x_next = self._ocp.model.kernel.step(xr, w, tau_ext)[:2 * n]  # (5.2a), RK4
        output.SetFromVector(x_next if np.all(np.isfinite(x_next)) else x)


def add_delay_compensation(builder, controller, estimated_state, measured_force, u_applied):
    """Insert the predictor between the state's source port and the controller's
    ``estimated_state`` input; ``measured_force``, ``u_applied``: the source ports of the
    force and of the torque acting over the coming period."""
    predictor = builder.AddNamedSystem("transport_delay_predictor",
                                       TransportDelayPredictor(controller))
    builder.Connect(estimated_state, predictor.GetInputPort("estimated_state"))
    builder.Connect(measured_force, predictor.GetInputPort("measured_force"))
    builder.Connect(u_applied, predictor.GetInputPort("u_applied"))
    builder.Connect(predictor.GetOutputPort("predicted_state"),
                    controller.GetInputPort("estimated_state"))
    return predictor
