"""The NMPC controller block: predictive path following with force feedback (2.26, 4.41)."""

from __future__ import annotations

import logging

import numpy as np
from pydrake.systems.framework import BasicVector, Context

from mpfc_drake.admittance import ForceDirection, make_admittance
from mpfc_drake.config import Scenario
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.paths import Path
from mpfc_drake.robot import JointFriction, RobotModel
from mpfc_drake.systems.controller_base import ControllerBase

log = logging.getLogger(__name__)


def make_solver(ocp: PathFollowingOcp, solver: str, max_iterations: int,
                qp_solver: str = "clarabel"):
    """The solver object for controller.solver (snopt | ipopt | rti)."""
    if solver == "rti":
        from mpfc_drake.ocp.rti import RtiSolver

        return RtiSolver(ocp, qp_solver)
    from mpfc_drake.ocp.nlp import NlpSolver

    return NlpSolver(ocp, solver, max_iterations)


class NmpcController(ControllerBase):
    """Sampled-data NMPC: one OCP solve per period, the first input applied.

    .. pydrake_system::

        name: NmpcController
        input_ports:
        - estimated_state
        - measured_force
        output_ports:
        - u
        - reference
        - diagnostics
        - predicted_trajectory

    At t_k: x_0 = (q_k, v_est_k, theta_k, theta'_k [, gamma_k, gamma'_k]), the virtual states
    (timing law, admittance) being the previous plan's prediction for t_k (4.41c, 4.41d)
    (at k = 0: theta_0 from the nearest point (2.28), everything else 0). The measured force
    is held over the horizon (Remark 5.1). The OCP is solved warm-started at the shifted
    previous plan, u_k = w_0[:2] is latched, and the shifted plan is kept in discrete state
    (the warm start lives in the context, not in the Python object).

    Fallback when a solve fails: the previous plan's next input, clipped to the bounds, and
    the previous plan shifted; counted in diagnostics[fallbacks] and logged, never raised.
    predicted_trajectory: the current plan X, flattened ((N+1) nx).
    """

    def __init__(self, ocp: PathFollowingOcp, solver: str = "snopt", max_iterations: int = 100,
                 delay_steps: int = 0, delay_compensation: bool = False,
                 assumed_stiffness: float | None = None, qp_solver: str = "clarabel"):
        self.ocp = ocp
        N, nx, nu = ocp.N, ocp.nx, ocp.nu
        self._nX = (N + 1) * nx
        self._nW = N * nu
        self._delay = delay_steps if delay_compensation else 0
        # extra state: [plan valid flag, X, W, last d tool positions (2 d)]
        super().__init__(ocp.s.period_s,
                         extra_state_size=1 + self._nX + self._nW + 2 * self._delay)
        self.solver = make_solver(ocp, solver, max_iterations, qp_solver)
        self.solver_name = solver
        self._k_hat = assumed_stiffness
        self.DeclareVectorOutputPort("predicted_trajectory", self._nX, self._calc_plan,
                                     prerequisites_of_calc={self.xd_ticket()})

    @classmethod
    def from_scenario(cls, scenario: Scenario, robot: RobotModel, path: Path,
                      direction: ForceDirection, friction: JointFriction | None):
        c = scenario.controller
        ocp = PathFollowingOcp(robot, direction, OcpSettings.from_scenario(scenario),
                               make_admittance(scenario), friction)
        return cls(ocp, c.solver, c.max_iterations, scenario.force_sensor.delay_steps,
                   c.delay_compensation, scenario.assumed_stiffness, c.qp_solver)

    # -- state layout ------------------------------------------------------------------
    def _unpack(self, extra: np.ndarray):
        ocp = self.ocp
        X = extra[1:1 + self._nX].reshape(ocp.N + 1, ocp.nx)
        W = extra[1 + self._nX:1 + self._nX + self._nW].reshape(ocp.N, ocp.nu)
        Y = extra[1 + self._nX + self._nW:].reshape(self._delay, 2)
        return extra[0] > 0.5, X, W, Y

    def _pack(self, X, W, Y) -> np.ndarray:
        return np.concatenate([[1.0], X.ravel(), W.ravel(), Y.ravel()])

    def _calc_plan(self, context: Context, output: BasicVector) -> None:
        extra = context.get_discrete_state(self._extra).get_value()
        output.SetFromVector(extra[1:1 + self._nX])

    # -- delay compensation (Sec. 2.3.2) --------------------------------------------------
    def _compensate(self, f_meas: np.ndarray, y_now: np.ndarray, Y: np.ndarray, theta: float):
        """Force now from the force d samples ago: move it along the environment model by
        the tool's displacement over the delay (stored positions), f + k^ (y_k - y_{k-d})
        projected on d: the model forward-simulated over the delay with stored data."""
        if self._delay == 0 or self._k_hat is None:
            return f_meas, Y
        d = self.ocp.direction(theta)
        y_old = Y[-1]
        # force on the tool grows opposite to d as the tool moves along d into the surface
        f = f_meas - self._k_hat * d * float(d @ (y_now - y_old))
        Y = np.vstack([y_now, Y[:-1]])
        return f, Y

    # -- the update -------------------------------------------------------------------------
    def compute(self, t, x_est, f_meas, ref, extra):
        ocp = self.ocp
        valid, X_prev, W_prev, Y = self._unpack(extra)
        virtual = X_prev[0, 4:] if valid else ref[: ocp.nx - 4]
        x0 = ocp.initial_state(x_est, virtual)
        if self._delay:
            y_now = ocp.robot.tool_position(x0[:2])
            if not valid:
                Y = np.tile(y_now, (self._delay, 1))
            f_meas, Y = self._compensate(f_meas, y_now, Y, x0[4])
        ocp.set_parameters(x0[:2], x0[4], f_meas)
        if valid:
            X_guess, W_guess = X_prev, W_prev
        else:
            W_guess = np.zeros((ocp.N, ocp.nu))
            X_guess = ocp.rollout(x0, W_guess)
        try:
            sol = self.solver.solve(x0, X_guess, W_guess, cold=not valid)
            ok = sol.ok
        except Exception as e:  # a solver failure never crashes the simulation
            log.warning("NMPC solve raised at t=%.4f: %s", t, e)
            sol, ok = None, False
        if ok:
            X, W = sol.X, sol.W
        else:
            log.warning("NMPC solve failed at t=%.4f (%s): fallback to the previous plan",
                        t, None if sol is None else sol.status)
            W = np.array([ocp.clip_input(w) for w in W_guess])
            X = ocp.rollout(x0, W)
        u = np.clip(W[0, :2], ocp.w_lower[:2], ocp.w_upper[:2])
        # Shift: the plan for t_{k+1} starts at the predicted x_1; the last input repeats.
        X_next, W_next = getattr(self.solver, "shift", ocp.shift)(X, W)
        reference = np.zeros(4)
        reference[: ocp.nx - 4] = x0[4:]
        info = {"ok": ok, "cost": sol.cost if ok else np.nan,
                "iterations": sol.iterations if sol is not None else 0,
                "feedback_time": getattr(self.solver, "last_feedback_s", None),
                "qp_path": getattr(self.solver, "last_qp_path", -1)}
        return u, reference, self._pack(X_next, W_next, Y), info
