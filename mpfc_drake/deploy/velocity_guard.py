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
brake can still stop short of the bound. The brake (VelocityGuard.brake, the station's
brake-and-hold) takes a share s r of q' off each period against the arm's dynamics and the
contact (r = mpfc_drake.braking.BRAKE_RATE, s <= 1 its scale under the torque bound, taken
at the present q'), so from q'+ the joint travels about delta q'+ / (s r) more; with
q+ ~ q + delta (q' + q'+) / 2 the joint stays within its bound when
q'+ <= (q_bound - q - delta q' / 2) / (delta (1/2 + 1/(s r))), mirrored at -q_bound, and never
less than 0 (moving away from a bound is always allowed).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpfc_drake.braking import BRAKE_RATE

#: The guard's target inside v_bound [-]: q'+ is kept within (1 - GUARD_MARGIN) v_bound.
#: It covers the RK4 prediction's worst one-period error against the station's simulation
#: measured over the transport-fault runs of both arms (docs/deployment.md).
GUARD_MARGIN = 2e-3
#: Bisection steps on alpha when the prediction is not affine enough in it [-].
BISECTION_STEPS = 12
#: The brake's scale the position targets assume at the least (a brake that cannot slow
#: the arm keeps every joint from moving towards its bound) [-].
MIN_BRAKE_SCALE = 1e-9
#: Points on alpha in [0, 1] searched when neither the command nor the brake keeps [-].
ALPHA_GRID = 65


class VelocityGuard:
    """The guard of one DeployArm (its station's contact law, its robot model, period,
    bounds and brake). predict(t, q, v, tau): q' at t + delta [rad/s]. limited(t, q, v, u):
    (the torque to apply [N m], whether it was limited)."""

    def __init__(self, arm):
        self.arm = arm
        self._plant = arm.station.GetSubsystemByName("plant")
        self._context = arm.station.CreateDefaultContext()  # a scratch context
        self._plant_context = self._plant.GetMyMutableContextFromRoot(self._context)
        self._force = arm.station.GetOutputPort("contact_force")
        self._model = arm.robot.model
        self._data = self._model.createData()
        self.target = (1.0 - GUARD_MARGIN) * np.asarray(arm.v_bound, dtype=float)
        self._q_bound = np.asarray(arm.q_bound, dtype=float)
        # prepare's (t, q, v, brake, targets, torques, the brake's scale)
        self._prepared: tuple | None = None

    def brake(self, t: float, q: np.ndarray, v: np.ndarray,
              torques: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, float]:
        """(the brake-and-hold torque [N m], its scale s in [0, 1]): u = h + s d with the
        hold h = c(q, q') - J(q)^T f(q, q', t) and the damping d = -r M(q) q' / delta
        (r = BRAKE_RATE), so that q'' = -s r q' / delta by (5.1) (g(q) compensated): every
        joint loses the share s r of its q' in a period, whatever the contact and the other
        joints' coupling push it with. s is the largest in [0, 1] that keeps |u_i| <=
        u_bound_i; where the hold alone needs more, the hold scaled into the bounds (s = 0).
        The damping brake of mpfc_drake.braking alone lets a contact that the command was
        holding push a joint at rest, the light wrist first, past its position bound.
        ``torques``: _torques at this state, if already known; at the state :meth:`prepare`
        was given, its brake."""
        if torques is None and (p := self._prepared_at(t, q, v)) is not None:
            return p[3], p[6]
        m, d, h = self._model, self._data, self.arm.period
        ub = np.asarray(self.arm.u_bound, dtype=float)
        tau_ext, g = self._torques(t, q, v) if torques is None else torques
        c = pin.rnea(m, d, q, v, np.zeros_like(v)) - g
        hold = c - tau_ext  # (5.1): cancels all but M(q) q''
        peak = float(np.max(np.abs(hold) / ub))
        if peak > 1.0:
            return hold / peak, 0.0
        damping = -BRAKE_RATE * (self.arm.robot.mass_matrix(q) @ v) / h
        moving = damping != 0.0
        room = (ub[moving] - np.sign(damping[moving]) * hold[moving]) / np.abs(damping[moving])
        scale = float(min(1.0, room.min())) if moving.any() else 1.0
        return hold + scale * damping, scale

    def targets(self, q: np.ndarray, v: np.ndarray,
                scale: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) targets of q' at t + delta [rad/s]: within +-target, and towards a
        position bound no faster than the brake at (q, q') (its ``scale`` s) can stop short
        of it (module docstring)."""
        h = self.arm.period
        reach = h * (0.5 + 1.0 / (max(scale, MIN_BRAKE_SCALE) * BRAKE_RATE))
        upper = np.maximum(0.0, (self._q_bound - q - 0.5 * h * v) / reach)
        lower = np.minimum(0.0, (-self._q_bound - q - 0.5 * h * v) / reach)
        return np.maximum(-self.target, lower), np.minimum(self.target, upper)

    def contact_force(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """f(q, q', t) [N]: the station's contact law at the arm state (q, q')."""
        self._context.SetTime(t)
        self._plant.SetPositionsAndVelocities(self._plant_context, np.concatenate([q, v]))
        return self._force.Eval(self._context)

    def _torques(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J(q)^T f(q, q', t), g(q)) [N m]: what acceleration adds to the command."""
        m, d = self._model, self._data
        tau_ext = self.arm.robot.tool_jacobian(q).T @ self.contact_force(t, q, v)  # J^T f
        return tau_ext, pin.computeGeneralizedGravity(m, d, q).copy()

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                     torques: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """q'' [rad/s^2] = M(q)^-1 (tau + J(q)^T f - c(q, q')) (5.1, g(q) compensated), by
        Pinocchio's ABA with the model's own g(q) added back to the torque; ``torques``:
        _torques at this state, if already known."""
        tau_ext, g = self._torques(t, q, v) if torques is None else torques
        return pin.aba(self._model, self._data, q, v, tau + tau_ext + g).copy()  # (5.1)

    def prepare(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Compute ahead, at (t, q, q') (e.g. while the station waits for the command), what
        limited needs there that does not depend on the command: the brake, the targets and
        the first RK4 stage's torques. limited at that state then only adds what the command
        changes, with the same numbers."""
        q, v = np.asarray(q, dtype=float).copy(), np.asarray(v, dtype=float).copy()
        torques = self._torques(t, q, v)
        b, scale = self.brake(t, q, v, torques)
        self._prepared = (t, q, v, b, self.targets(q, v, scale), torques, scale)

    def _prepared_at(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple | None:
        p = self._prepared
        if p is not None and p[0] == t and np.array_equal(p[1], q) and np.array_equal(p[2], v):
            return p
        return None

    def predict(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q' at t + delta [rad/s] under tau held: one RK4 step of (5.1)."""
        h = self.arm.period
        p = self._prepared_at(t, q, v)
        a1 = self.acceleration(t, q, v, tau, None if p is None else p[5])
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

    @staticmethod
    def _violation(v_next: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> float:
        """How far [rad/s] the worst q'_i of ``v_next`` is outside its targets (0: kept)."""
        lower, upper = bounds
        return float(np.max(np.maximum(0.0, np.maximum(lower - v_next, v_next - upper))))

    def limited(self, t: float, q: np.ndarray, v: np.ndarray,
                u: np.ndarray) -> tuple[np.ndarray, bool]:
        """(the torque to apply [N m], whether it was limited): u, or where u held over one
        period would take some q'_i beyond its targets (``targets``: the speed and the
        position bound), b + alpha (u - b) between the brake b and u.

        When the brake keeps every target: the largest alpha in [0, 1] found that keeps them
        (alpha from the prediction's affine interpolation, then bisected until the prediction
        keeps them). Never more than the controller asked, towards the brake.

        When the brake does not keep them either (under the torque bound, or as the dynamics
        change over the period): the alpha whose prediction is least outside the targets,
        and never one worse than the command's own prediction, so that the guard cannot
        take the arm further out than the controller would have (then u itself, reported
        as not limited)."""
        q, v, u = (np.asarray(x, dtype=float) for x in (q, v, u))
        p = self._prepared_at(t, q, v)
        if p is None:
            b, scale = self.brake(t, q, v)  # arm.brake_torque
            bounds = self.targets(q, v, scale)
        else:
            b, bounds = p[3], p[4]
        v_cmd = self.predict(t, q, v, u)
        if self._keeps(v_cmd, bounds):
            return u, False
        a = self.predict(t, q, v, b)  # q'+ at alpha = 0
        d = v_cmd - a  # its change per unit alpha (affine to first order)
        if not self._keeps(a, bounds):
            return self._least_violation(t, q, v, u, b, a, d, v_cmd, bounds)
        alpha = 1.0
        for ai, di, lo_i, hi_i in zip(a, d, *bounds, strict=True):
            if di > 0.0 and ai + di > hi_i:
                alpha = min(alpha, (hi_i - ai) / di)
            elif di < 0.0 and ai + di < lo_i:
                alpha = min(alpha, (lo_i - ai) / di)
        alpha = float(np.clip(alpha, 0.0, 1.0))
        if alpha > 0.0 and not self._keeps(self.predict(t, q, v, b + alpha * (u - b)), bounds):
            lo, hi = 0.0, alpha  # lo keeps the targets (the brake does), hi does not
            for _ in range(BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                if self._keeps(self.predict(t, q, v, b + mid * (u - b)), bounds):
                    lo = mid
                else:
                    hi = mid
            alpha = lo
        return b + alpha * (u - b), True

    def _least_violation(self, t, q, v, u, b, a, d, v_cmd, bounds) -> tuple[np.ndarray, bool]:
        """Neither u nor the brake keeps the targets: the alpha of b + alpha (u - b) whose
        affine prediction a + alpha d is least outside them (on a grid of ALPHA_GRID points),
        checked by its own prediction against the command's; u when none does better."""
        alphas = np.linspace(0.0, 1.0, ALPHA_GRID)
        lower, upper = bounds
        v_next = a[None, :] + alphas[:, None] * d[None, :]
        worst = np.max(np.maximum(0.0, np.maximum(lower - v_next, v_next - upper)), axis=1)
        alpha = float(alphas[np.flatnonzero(worst <= worst.min() + 1e-12)[-1]])  # the largest
        if alpha < 1.0:
            torque = b + alpha * (u - b)
            if self._violation(self.predict(t, q, v, torque), bounds) \
                    < self._violation(v_cmd, bounds):
                return torque, True
        return u, False
