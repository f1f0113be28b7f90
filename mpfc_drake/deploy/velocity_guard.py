"""The station's velocity guard (the robot controller's joint-speed monitoring): a fresh
command whose one-period prediction takes some |q'_i| beyond its target is pulled towards
the brake just enough to keep every target.

The prediction integrates the arm's own dynamics over the period delta with the command
held: M(q) q'' = tau + J(q)^T f(q, q', t) - c(q, q') (5.1 with g(q) compensated by the FRI;
c the velocity product terms), by one RK4 step whose stages evaluate the station's contact
law at the stage's state. Holding the contact force over the period instead misses its
change with the tool's motion (5e3 N/m on the light wrist: up to 6 % of joint 6's bound in a
period); with it, the prediction's worst error over fault runs of both arms is below
``GUARD_MARGIN`` of each bound, and the target is that far inside the bound.

The guard also keeps the position bound: towards |q_i| = q_bound_i, q'_i is kept to what the
brake can still stop short of the bound. The brake takes a share s r of q' off each period
(mpfc_drake.braking: r its rate, s <= 1 its scale under the torque bound, taken at the
present q'), so from q'+ the joint travels about delta q'+ / (s r) more; with
q+ ~ q + delta (q' + q'+) / 2 the joint stays within its bound when
q'+ <= (q_bound - q - delta q' / 2) / (delta (1/2 + 1/(s r))), mirrored at -q_bound, and never
less than 0 (moving away from a bound is always allowed).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpfc_drake.braking import BRAKE_RATE, brake_torque

#: The guard's target inside v_bound [-]: q'+ is kept within (1 - GUARD_MARGIN) v_bound.
#: It covers the RK4 prediction's worst one-period error against the station's simulation
#: measured over the transport-fault runs of both arms (docs/deployment.md).
GUARD_MARGIN = 2e-3
#: Bisection steps on alpha when the prediction is not affine enough in it [-].
BISECTION_STEPS = 12


class VelocityGuard:
    """The guard of one DeployArm (its station's contact law, its robot model, period,
    bounds and brake). predict(t, q, v, tau): q' at t + delta [rad/s]. limited(t, q, v, u):
    (the torque to apply [N m], whether it was limited)."""

    def __init__(self, arm):
        self.arm = arm
        self._station = arm.station
        self._plant = arm.station.GetSubsystemByName("plant")
        self._context = arm.station.CreateDefaultContext()  # a scratch context
        self._plant_context = self._plant.GetMyMutableContextFromRoot(self._context)
        self._force = arm.station.GetOutputPort("contact_force")
        self._model = arm.robot.model
        self._data = self._model.createData()
        self.target = (1.0 - GUARD_MARGIN) * np.asarray(arm.v_bound, dtype=float)
        self._q_bound = np.asarray(arm.q_bound, dtype=float)

    def targets(self, q: np.ndarray, v: np.ndarray, mass_matrix: np.ndarray,
                brake: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) targets of q' at t + delta [rad/s]: within +-target, and towards a
        position bound no faster than ``brake`` (the arm's at (q, q'), M(q) its
        ``mass_matrix``) can stop short of it (module docstring)."""
        h = self.arm.period
        free = BRAKE_RATE * (mass_matrix @ v) / h  # |brake| uncapped
        scale = float(np.linalg.norm(brake) / np.linalg.norm(free)) if np.any(free) else 1.0
        reach = h * (0.5 + 1.0 / (scale * BRAKE_RATE))
        upper = np.maximum(0.0, (self._q_bound - q - 0.5 * h * v) / reach)
        lower = np.minimum(0.0, (-self._q_bound - q - 0.5 * h * v) / reach)
        return np.maximum(-self.target, lower), np.minimum(self.target, upper)

    def contact_force(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """f(q, q', t) [N]: the station's contact law at the arm state (q, q')."""
        self._context.SetTime(t)
        self._plant.SetPositionsAndVelocities(self._plant_context, np.concatenate([q, v]))
        return self._force.Eval(self._context)

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray,
                     tau: np.ndarray) -> np.ndarray:
        """q'' [rad/s^2] = M(q)^-1 (tau + J(q)^T f - c(q, q')) (5.1, g(q) compensated), by
        Pinocchio's ABA with the model's own g(q) added back to the torque."""
        m, d = self._model, self._data
        tau_ext = self.arm.robot.tool_jacobian(q).T @ self.contact_force(t, q, v)  # J^T f
        tau_g = tau + tau_ext + pin.computeGeneralizedGravity(m, d, q)  # (5.1)
        return pin.aba(m, d, q, v, tau_g).copy()

    def predict(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q' at t + delta [rad/s] under tau held: one RK4 step of (5.1)."""
        h = self.arm.period
        a1 = self.acceleration(t, q, v, tau)
        v2 = v + 0.5 * h * a1
        a2 = self.acceleration(t + 0.5 * h, q + 0.5 * h * v, v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = self.acceleration(t + 0.5 * h, q + 0.5 * h * v2, v3, tau)
        v4 = v + h * a3
        a4 = self.acceleration(t + h, q + h * v3, v4, tau)
        return v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)

    @staticmethod
    def _keeps(v_next: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> bool:
        lower, upper = bounds
        return bool(np.all((lower <= v_next) & (v_next <= upper)))

    def limited(self, t: float, q: np.ndarray, v: np.ndarray,
                u: np.ndarray) -> tuple[np.ndarray, bool]:
        """(the torque to apply [N m], whether it was limited): u, or where u held over one
        period would take some q'_i beyond its targets (``targets``: the speed and the
        position bound), b + alpha (u - b) between the
        brake b and u with the largest alpha in [0, 1] found that keeps every target
        (alpha from the prediction's affine interpolation, then bisected until the
        prediction keeps them). Never more than the controller asked, towards the brake;
        the brake itself (alpha = 0) when no alpha keeps them."""
        q, v, u = (np.asarray(x, dtype=float) for x in (q, v, u))
        mass_matrix = self.arm.robot.mass_matrix(q)
        b = brake_torque(mass_matrix, v, self.arm.period, self.arm.u_bound)  # arm.brake_torque
        bounds = self.targets(q, v, mass_matrix, b)
        v_cmd = self.predict(t, q, v, u)
        if self._keeps(v_cmd, bounds):
            return u, False
        a = self.predict(t, q, v, b)  # q'+ at alpha = 0
        d = v_cmd - a  # its change per unit alpha (affine to first order)
        alpha = 1.0
        for ai, di, lo_i, hi_i in zip(a, d, *bounds, strict=True):
            if di > 0.0 and ai + di > hi_i:
                alpha = min(alpha, (hi_i - ai) / di)
            elif di < 0.0 and ai + di < lo_i:
                alpha = min(alpha, (lo_i - ai) / di)
        alpha = float(np.clip(alpha, 0.0, 1.0))
        if alpha > 0.0 and not self._keeps(self.predict(t, q, v, b + alpha * (u - b)), bounds):
            lo, hi = 0.0, alpha  # lo keeps the targets (or is the brake), hi does not
            for _ in range(BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                if self._keeps(self.predict(t, q, v, b + mid * (u - b)), bounds):
                    lo = mid
                else:
                    hi = mid
            alpha = lo
        return b + alpha * (u - b), True
