"""The arm model of arm/dynamics.py against Pinocchio itself: its ABA (Featherstone 2008,
Table 7.1), computeABADerivatives (Carpentier and Mansard, RSS 2018) and the tool frame's
Jacobian, all without gravity (the controller's model (5.1): the FRI adds g(q), SPEC 1)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.arm.friction import JointFriction


def pinocchio_reference(model: pin.Model, tool_frame: int, q, v, tau,
                        friction: JointFriction | None = None) -> list[np.ndarray]:
    """Pinocchio's (q'', dq''/dq, dq''/dv, M^-1, y, dy/dq) without gravity, for the checks:
    aba, computeABADerivatives and the tool frame's LOCAL_WORLD_ALIGNED Jacobian."""
    model = model.copy()
    model.gravity = pin.Motion.Zero()
    data = model.createData()
    fric = np.zeros(model.nv) if friction is None else friction.torque(v)
    acc = pin.aba(model, data, q, v, tau - fric).copy()
    pin.computeABADerivatives(model, data, q, v, tau - fric)
    Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
    dv = data.ddq_dv.copy()
    if friction is not None:
        dv -= Minv * friction.derivative(v)[None, :]
    pin.forwardKinematics(model, data, q)
    y = pin.updateFramePlacement(model, data, tool_frame).translation.copy()
    J = pin.computeFrameJacobian(model, data, q, tool_frame, pin.LOCAL_WORLD_ALIGNED)[:3]
    return [acc, data.ddq_dq.copy(), dv, Minv, y, J.copy()]


def check_against_pinocchio(dynamics: ArmDynamics, model: pin.Model, tool_frame: int,
                            samples: int = 20, seed: int = 0) -> dict[str, float]:
    """Worst relative error max|ours - Pinocchio| / max|Pinocchio| of each quantity over
    ``samples`` random states (q inside the position limits, |q'| <= 1 rad/s,
    |tau| <= 10 N m)."""
    f = dynamics.function("arm_dynamics_check")
    rng = np.random.default_rng(seed)
    names = ("acceleration", "d_acc_dq", "d_acc_dv", "d_acc_dtau", "tool_position",
             "tool_jacobian", "acceleration_id")
    worst = dict.fromkeys(names, 0.0)
    n = dynamics.n
    for _ in range(samples):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        v, tau = rng.uniform(-1.0, 1.0, n), rng.uniform(-10.0, 10.0, n)
        ours = [np.asarray(o.full()) for o in f(q, v, tau)]
        ref = pinocchio_reference(model, tool_frame, q, v, tau, dynamics.friction)
        ref.append(ref[0])  # q'' again, for M^-1 (tau - tau_F - c)
        for key, o, r in zip(names, ours, ref, strict=True):
            err = np.max(np.abs(o.reshape(r.shape) - r)) / max(np.max(np.abs(r)), 1e-300)
            worst[key] = max(worst[key], float(err))
    return worst
