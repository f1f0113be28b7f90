"""The NMPC controller block: predictive path following with force feedback (2.26, 4.41)."""

from __future__ import annotations

import logging
import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context

from mpfc_drake.admittance import CONTACT_FORCE_FRACTION, ContactAntiWindup
from mpfc_drake.braking import brake_torque
from mpfc_drake.feasibility import torque_ratio
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.ocp.solution import Solver
from mpfc_drake.systems.controller_base import ControllerBase
from mpfc_drake.systems.nmpc_settings import NmpcSettings

log = logging.getLogger(__name__)
_vdot = np.vdot

#: A measured force is implausible when its contact torque J(q)^T f exceeds the torque bounds
#: this many times over (max_i |(J^T f)_i| / u_bound_i): the arm, whose |u| is bounded, cannot
#: be pressing that hard, so a jump into that range is a sensor fault, not a contact.
SENSOR_FAULT_TORQUE_RATIO = 2.0
#: ... or when the force exceeds this many times F_d (a task that presses F_d): the NMPC's
#: model holds the measured force on the arm (Remark 5.1), so a wrong one of a few F_d
#: already drives a light joint (the seven-joint wrist) past its bound in one period.
SENSOR_FAULT_FORCE_FRACTION = 3.0
#: The longest a sensor fault holds the last plausible force [s]; a force that stays beyond
#: SENSOR_FAULT_TORQUE_RATIO longer than this is trusted again (and the fallback bounds it).
MAX_SENSOR_FAULT_S = 0.5
#: The shifted previous plan is replayed only while every |q'_i| is within this fraction of
#: its bound: an open-loop input that no longer fits the measured motion is not applied.
PLAN_FALLBACK_VELOCITY_FRACTION = 0.8
#: Braking holds the contact only while, one period on, it does not drive a joint faster than
#: this fraction of its velocity bound (braking_torque).
HOLD_FADE_VELOCITY_FRACTION = 0.5
#: Braking holds a force of at most this many times F_d (the measured force, capped).
HOLD_FORCE_FRACTION = 1.5


def all_finite(*arrays) -> bool:
    """np.isfinite(a).all() of every array (or list of floats), cheaper: an IEEE sum with a
    NaN or an infinity in it is not finite, so a finite sum proves every entry finite (for
    a matrix the sum of its squares, one BLAS call); only a sum that is not (an entry that
    is not, or an overflow) takes the entry-wise test."""
    total = 0.0
    for a in arrays:  # lists and vectors in Python floats (cheaper for a few entries)
        if isinstance(a, list):
            total += sum(a)
        else:
            total += sum(a.tolist()) if a.ndim == 1 else float(_vdot(a, a))
    return math.isfinite(total) or all(bool(np.isfinite(np.asarray(a, dtype=float)).all())
                                       for a in arrays)


def braking_torque(v: np.ndarray, held_torque: np.ndarray, measured_torque: np.ndarray,
                   mass_matrix: np.ndarray, period_s: float, v_bound: np.ndarray,
                   u_bound: np.ndarray) -> np.ndarray:
    """The fallback's brake: the sampled brake of mpfc_drake.braking (-r M(q) q' / delta,
    which only takes energy out of the arm, whatever its inertia) plus a hold of the contact,
    within |u| <= u_bound.

    The hold -tau_h (tau_h = J^T f of a held force on the tool, Remark 5.1: in contact the
    arm keeps pressing as it did) is scaled so that it needs at most the torque bounds, then
    by the largest alpha in [0, 1] with which the velocity one period on,
    q'+ = q' + M^-1 (u + tau_m) delta ((5.1), g(q) compensated, tau_m = J^T f of the measured
    force: in contact the surface's reaction), stays within HOLD_FADE_VELOCITY_FRACTION of
    its bound on every joint the hold would speed up: with the surface gone, or a measured
    force that is wrong, the hold cannot drive a joint, however light, towards its bound."""
    tau = np.nan_to_num(np.asarray(held_torque, dtype=float), nan=0.0, posinf=0.0,
                        neginf=0.0)
    ratio = float(np.max(np.abs(tau) / u_bound))
    if ratio > 1.0:
        tau = tau / ratio
    brake = brake_torque(mass_matrix, v, period_s, u_bound)
    reaction = np.nan_to_num(np.asarray(measured_torque, dtype=float), nan=0.0, posinf=0.0,
                             neginf=0.0)
    a = v + np.linalg.solve(mass_matrix, brake + reaction) * period_s  # q'+ without the hold
    dv = np.linalg.solve(mass_matrix, -tau) * period_s  # the hold's share of q'+
    alpha = 1.0
    for ai, di, vb in zip(a.tolist(), dv.tolist(), (HOLD_FADE_VELOCITY_FRACTION
                                                     * v_bound).tolist(), strict=True):
        limit = max(vb, abs(ai))
        if abs(ai + di) > limit and di != 0.0:
            alpha = min(alpha, max(((limit if di > 0.0 else -limit) - ai) / di, 0.0))
    return np.clip(brake - alpha * tau, -u_bound, u_bound)


def make_solver(ocp: PathFollowingOcp, solver: str, max_iterations: int,
                qp_solver: str = "clarabel") -> Solver:
    """The solver object for controller.solver (snopt | ipopt | rti)."""
    if solver == "rti":
        from mpfc_drake.solvers.rti import RtiSolver

        return RtiSolver(ocp, qp_solver)
    from mpfc_drake.solvers.nlp import NlpSolver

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

    Ports for n joints and an m-dimensional tool point (the OCP's layout, ocp/layout.py):
    estimated_state (q, v_est) (2n), measured_force (m) [N], u (n) [N m].

    At t_k: x_0 = (q_k, v_est_k, theta_k, theta'_k [, gamma_k, gamma'_k]), the virtual states
    (timing law, admittance) being the previous plan's prediction for t_k (4.41c, 4.41d)
    (at k = 0: theta_0 from the nearest point (2.28), everything else 0). The measured force
    is held over the horizon (Remark 5.1); with a force delay its contact torque J^T f
    (5.2a) is low-passed over a multiple of the delay (contact_torque_gain,
    mpfc_drake.admittance). The OCP is solved warm-started at the shifted
    previous plan, u_k = w_0's u is latched, and the shifted plan is kept in discrete state
    (the warm start lives in the context, not in the Python object).

    Sensor faults: a measured force that jumps into a range the arm cannot be pressing
    against (its contact torque beyond SENSOR_FAULT_TORQUE_RATIO times the torque bounds, or
    the force beyond SENSOR_FAULT_FORCE_FRACTION F_d)
    is held for one sample, then for as long as the arm's motion shows it is not real (the
    last plausible force is used instead), for at most MAX_SENSOR_FAULT_S (the samples the
    motion rejected counted in diagnostics[sensor_faults], one warning a streak).

    Fallback when a solve fails (or raises, or returns non-finite values; counted in
    diagnostics[fallbacks], logged, never raised): it can only slow the arm. The last
    successful plan, shifted, while it lasts (N - 1 samples), while every |q'_i| is
    within PLAN_FALLBACK_VELOCITY_FRACTION of its bound and while the measured force its
    inputs hold is there (not a held sensor fault, a stale sample or a lost contact:
    _stale_force, _contact_lost; braking then holds no force but a sensor fault's last
    plausible one); then braking to rest
    (braking_torque): u = -r M(q) v / delta - alpha J^T F within the torque bounds
    (mpfc_drake.braking: a share r of the velocity off each period), F the plausible
    measured force held (Remark 5.1) up to HOLD_FORCE_FRACTION F_d, alpha what keeps the
    joints it would speed up within HOLD_FADE_VELOCITY_FRACTION of their bounds a period
    on. The virtual states are
    re-initialized from the measurement (fallback_virtual_state) and the solver is
    cold-started at the next sample, so the run recovers when the cause goes away.
    predicted_trajectory: the current plan X, flattened ((N+1) nx).
    The OCP's parameters p of each solve (ocp.parameters) are kept in discrete state too:
    the delay compensation's forward simulation holds the previous sample's contact torque.
    """

    #: gamma_d of the solves [m]; None: the admittance's own (4.30) (AdaptiveNmpcController
    #: sets it from the stiffness estimate at each update).
    gamma_reference: float | None = None

    def __init__(self, ocp: PathFollowingOcp, settings: NmpcSettings | None = None):
        """The block on ``ocp`` with its own ``settings`` (None: NmpcSettings' defaults;
        systems/nmpc_settings.py's nmpc_settings reads them from a scenario of either arm)."""
        s = NmpcSettings() if settings is None else settings
        delay_steps, delay_method, assumed_stiffness = (s.delay_steps, s.delay_method,
                                                        s.assumed_stiffness)
        self.ocp = ocp
        self.layout = L = ocp.layout
        self._tau_gain = s.contact_torque_gain  # admittance.contact_torque_filter_gain
        self._lag_compensation = s.velocity_lag_compensation  # _velocity_at_sample
        N, nx, nu = ocp.N, ocp.nx, ocp.nu
        self._nX = (N + 1) * nx
        self._nW = N * nu
        self._delay = delay_steps if s.delay_compensation else 0
        self._delay_method = delay_method
        # rows of the delay buffer: tool positions (m, force_shift), or (q, v, u) (3n,
        # forward_simulation)
        self._row = 3 * L.n if delay_method == "forward_simulation" else L.m
        self._anti_windup = ContactAntiWindup.make(ocp.admittance, assumed_stiffness,
                                                   ocp.s.period_s)
        # extra state: [warm-start flag, samples of the plan left, X, W,
        #               last d buffer rows (d * row), the last solve's p
        #               [, f_lp, contact seen, depth_contact, force_contact,
        #               the tool's depth along d at the last delay_steps + 1 samples]]
        self._n_contact = 0 if self._anti_windup is None else 4 + delay_steps + 1
        # the sensor-fault record: [samples held so far, the last plausible force (m), the
        # last delay_steps + 1 samples' (q, q', u) (3n each), newest first]
        self._sensor_delay = int(delay_steps)
        self._n_sensor = 1 + L.m + 3 * L.n * (self._sensor_delay + 1)
        n_extra = (2 + self._nX + self._nW + self._row * self._delay + ocp.n_param
                   + self._n_contact + self._n_sensor)
        initial_extra = np.zeros(n_extra)
        initial_extra[n_extra - self._n_sensor + 1:] = np.nan  # nothing measured yet
        super().__init__(ocp.s.period_s, extra_state_size=n_extra,
                         initial_extra=initial_extra,
                         initial_reference=[s.initial_theta, 0.0, 0.0, 0.0], n_joints=L.n,
                         force_size=L.m)
        # the extra state's parts: slices and views of _pack's buffer, once
        a = 2 + self._nX
        b = a + self._nW
        c = b + self._row * self._delay
        e = c + ocp.n_param
        g = e + self._n_contact
        self._parts = (slice(2, a), slice(a, b), slice(b, c), slice(c, e), slice(e, g))
        self._sensor = slice(g, None)
        self._virtual0 = slice(2 + L.virtual.start, 2 + L.virtual.stop)  # X[0]'s virtual
        self._packed = np.empty(g + self._n_sensor)  # _pack's buffer
        out = self._packed
        self._packed_views = (out[:2], out[2:a].reshape(N + 1, nx), out[a:b].reshape(N, nu),
                              out[b:c].reshape(self._delay, self._row), out[c:e], out[e:g],
                              out[g:])
        self._u_bounds = tuple(zip(ocp.w_lower[:L.n].tolist(), ocp.w_upper[:L.n].tolist(),
                                   strict=True))  # |u_i| <= u_bound (4.41g) [N m]
        self._u_bound = np.asarray(ocp.s.u_bound, dtype=float)  # [N m]
        self._u_bound_list = self._u_bound.tolist()
        self._v_bound = np.asarray(ocp.s.v_bound, dtype=float)  # [rad/s]
        self._max_fault_samples = int(round(MAX_SENSOR_FAULT_S / ocp.s.period_s))
        a = ocp.admittance
        self._fault_force_N = (SENSOR_FAULT_FORCE_FRACTION * a.desired_force_N
                               if a is not None and a.desired_force_N > 0.0 else None)
        # y = h(q_0) is needed besides J (tool_terms): the delay buffer, the anti-windup,
        # the force residual's depth (3.31)
        self._needs_position = (bool(self._delay) or self._anti_windup is not None
                                or ocp.cost.force_residual)
        self.solver: Solver = make_solver(ocp, s.solver, s.max_iterations, s.qp_solver)
        self.solver_name = s.solver
        self._k_hat = assumed_stiffness
        self._initial_theta = float(s.initial_theta)
        self._start_plan: tuple[np.ndarray, np.ndarray] | None = None  # warm_start's (X, W)
        self._warm_q0: list[float] | None = None
        # faults: [start, end) [s] in which every solve fails
        self.solver_failure_windows: list[tuple[float, float]] = list(s.solver_failure_windows)
        self.DeclareVectorOutputPort("predicted_trajectory", self._nX, self._calc_plan,
                                     prerequisites_of_calc={self.xd_ticket()})

    # -- RTI's two phases, for a real-time loop ----------------------------------------
    def defer_preparation(self) -> bool:
        """Leave the solver's preparation of each next sample (RTI's preparation phase: the
        linearization at the shifted plan, the condensing, the QP's factorization) to
        :meth:`prepare_next`, so that an update computes u_k with the feedback phase alone.
        The numbers are the same; only when the work runs changes. False (and nothing
        changed) for a solver without the two phases."""
        if not hasattr(self.solver, "prepare_pending"):
            return False
        self.solver.defer_preparation = True
        return True

    def prepare_next(self) -> None:
        """The preparation the last update left pending (:meth:`defer_preparation`): a
        real-time loop runs it after sending u_k. A failure is logged and left to the next
        update, which then prepares from its own guess (or falls back)."""
        prepare = getattr(self.solver, "prepare_pending", None)
        if prepare is None:
            return
        try:
            prepare()
        except Exception as e:  # a solver failure never crashes the loop
            log.warning("NMPC preparation raised %s: %s", type(e).__name__, e)

    @classmethod
    def from_ocp(cls, ocp: PathFollowingOcp, settings: NmpcSettings) -> NmpcController:
        """The block on ``ocp`` with its own ``settings``: the constructor."""
        return cls(ocp, settings)

    # -- the start, solved when the block is built ---------------------------------------
    def warm_start(self, q0) -> bool:
        """Solve the first sample's OCP at the start q0 [rad] at rest, no force measured, to
        convergence, before the run: every solver's first-call set-up (the QP workspace, the
        compiled preparation, the NLP's first solve) is done here, not in the first sample,
        and the first sample's cold solve starts from this plan (a guess: it still iterates
        to convergence at the measured x_0, so a start off q0 is solved as before). Returns
        whether the solve succeeded (if not, the first sample starts from the rollout)."""
        ocp, L = self.ocp, self.layout
        q = np.asarray(q0, dtype=float).tolist()
        ref0 = [self._initial_theta, 0.0, 0.0, 0.0]
        x0 = q + [0.0] * L.n + ocp.viable_virtual_list(ref0[:L.n_virtual])  # (4.41b-d)
        theta0 = x0[L.theta]
        tool = ocp.tool_terms(q, theta0, self._needs_position)
        p = np.array(ocp.parameter_list(theta0, [0.0] * L.m, self.gamma_reference, tool))
        x0 = np.array(x0)
        W = np.zeros((ocp.N, ocp.nu))
        X = ocp.rollout(x0, W, p)
        self._start_plan = None
        self._warm_q0 = q
        stats = getattr(self.solver, "stats", None)  # the RTI's QP paths count samples only
        counted = None if stats is None else dict(stats)
        limit = getattr(self.solver, "cold_iterations", None)  # the RTI's; an NLP converges
        try:
            for _ in range(5):  # RTI: more rounds while its cold iterations ran out
                sol = self.solver.solve(x0, p, X, W, cold=True)
                if not (sol.ok and all_finite(sol.X, sol.W)):
                    log.debug("NMPC warm start at the start failed (%s)", sol.status)
                    return False
                X, W = sol.X.copy(), sol.W.copy()
                if limit is None or sol.iterations < limit:
                    break
        except Exception as e:  # a solver failure never stops the build
            log.debug("NMPC warm start at the start raised %s: %s", type(e).__name__, e)
            return False
        finally:
            if counted is not None:
                stats.update(counted)
        self._start_plan = (X, W)
        return True

    def follow_drawn(self, keys: tuple[str, ...], key: str, admittance_of) -> None:
        """Take the assumed stiffness k^_e [N/m] (the entry ``key`` of the ``keys``) from a
        ``scenario_draws`` input (the station's ScenarioDraws, systems/scenario_draws.py),
        read when the simulation is initialized: if it differs from the block's, the OCP's
        admittance becomes ``admittance_of(k^_e)`` (its damping and gamma_d, (4.30); the
        compiled model takes its numbers, nothing compiles), with the anti-windup and the
        delay compensation of that k^_e, and the start is solved again (warm_start). The
        block's Python objects follow the last initialized context: one simulation at a
        time on its diagram."""
        self._drawn_index = tuple(keys).index(key)
        self._admittance_of = admittance_of
        self._drawn_port = self.DeclareVectorInputPort("scenario_draws", len(keys))
        self.DeclareInitializationPublishEvent(self._follow_drawn)

    def _follow_drawn(self, context: Context):
        from pydrake.systems.framework import EventStatus

        k_hat = float(self._drawn_port.Eval(context)[self._drawn_index])
        if k_hat != self._k_hat:
            self.set_assumed_stiffness(k_hat)
        return EventStatus.Succeeded()

    def set_assumed_stiffness(self, k_hat: float) -> None:
        """k^_e [N/m] from now on (follow_drawn): the admittance of ``admittance_of``,
        the anti-windup and the delay compensation's k^_e, the start solved again."""
        admittance = self._admittance_of(k_hat)
        anti_windup = ContactAntiWindup.make(admittance, k_hat, self.ocp.s.period_s)
        if (anti_windup is None) != (self._anti_windup is None):  # the state's layout
            raise ValueError("assumed stiffness: the admittance's anti-windup would change")
        self.ocp.set_admittance(admittance)
        self._anti_windup = anti_windup
        self._k_hat = k_hat
        if self._warm_q0 is not None:
            self.warm_start(self._warm_q0)

    def _cold_guess(self, x0: np.ndarray, p: np.ndarray, record: list[float]):
        """(X, W) a cold solve starts from: before the first sample (no (q, q') recorded
        yet) warm_start's plan, else the rollout of zero inputs."""
        if self._start_plan is not None and math.isnan(record[1 + self.layout.m]):
            return self._start_plan[0].copy(), self._start_plan[1].copy()
        W = np.zeros((self.ocp.N, self.ocp.nu))
        return self.ocp.rollout(x0, W, p), W

    # -- state layout ------------------------------------------------------------------
    def _pack(self, warm: bool, plan_left: int, X, W, Y, p, contact, sensor) -> np.ndarray:
        """The extra state, written into one buffer allocated once (ControllerBase copies it
        into the context at once); p, contact and sensor: arrays or lists."""
        head, Xv, Wv, Yv, pv, cv, sv = self._packed_views
        head[:] = (float(warm), float(plan_left))
        Xv[...] = X
        Wv[...] = W
        if self._delay:
            Yv[...] = Y
        pv[:] = p
        if self._n_contact:
            cv[:] = contact
        sv[:] = sensor
        return self._packed

    # -- anti-windup while the contact is lost (ContactAntiWindup) --------------------------
    def _contact_anti_windup(self, rec: list, x0: list, p: list, y0, d0) -> list:
        """Update the contact record from the exerted force of this solve (p's f, (4.23))
        and the tool's depth along d when that force was sensed (delay_steps samples ago);
        while no contact is measured, hold gamma of x0 at most at the last contact's depth
        plus the margin, at rest, with the admittance input at its equilibrium there
        (F_d - f - k_d (gamma - gamma_d) = 0 of (4.38)). Lists of Python floats: x0 and p are
        changed in place; y0 = h(q_0), d0 = d(theta_0). Returns the new record (a list)."""
        if self._anti_windup is None:
            return []
        ocp, L = self.ocp, self.layout
        # depths newest first (0 before the start): now (4.39), then the record's but its oldest
        depths = [ocp.depth(y0, d0, x0[L.theta]), *rec[4:-1]]
        f_lp, seen, g_c, f_c, limit = self._anti_windup.update(
            rec[0], rec[1] > 0.5, rec[2], rec[3], p[L.force], depths[-1])
        if limit is not None and x0[L.gamma] >= limit:
            a = ocp.admittance
            x0[L.gamma], x0[L.gamma_dot] = limit, min(x0[L.gamma_dot], 0.0)
            p[L.force] = a.desired_force_N - a.stiffness_N_per_m * (limit
                                                                    - p[L.gamma_reference])
        return [f_lp, float(seen), g_c, f_c, *depths]

    def _contact_virtual_state(self, z: np.ndarray, rec: np.ndarray) -> np.ndarray:
        """The re-initialized virtual states z after a failed solve, gamma raised to the
        recorded contact (ContactAntiWindup.reinitialized_gamma), at rest along d when
        raised."""
        if self._anti_windup is None:
            return z
        gamma = self._anti_windup.reinitialized_gamma(float(z[2]), rec[1] > 0.5,
                                                      float(rec[2]), float(rec[3]))
        if gamma > z[2]:
            z = z.copy()
            z[2], z[3] = min(gamma, self.ocp.s.gamma_bounds[1]), 0.0
        return z

    def _calc_plan(self, context: Context, output: BasicVector) -> None:
        extra = context.get_discrete_state(self._extra).get_value()
        output.SetFromVector(extra[2:2 + self._nX])

    def _held_torque(self, J, f: list[float]) -> np.ndarray:
        """J^T f of the force the fallback holds [N m]: the plausible measured force ``f``
        on the tool, at most HOLD_FORCE_FRACTION F_d in magnitude (the task never presses
        harder; none without a force to exert)."""
        a = self.ocp.admittance
        cap = HOLD_FORCE_FRACTION * (a.desired_force_N if a is not None else 0.0)
        f = np.nan_to_num(np.asarray(f, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
        norm = float(np.linalg.norm(f))
        if norm > cap:
            f = f * (cap / norm)
        return np.asarray(J, dtype=float).T @ f

    def _arm_step(self, x_arm: list[float], u: list[float], tau) -> np.ndarray:
        """(q, q') one period on from ``x_arm`` under the torque ``u`` and the contact torque
        ``tau`` held [N m]: the OCP model's compiled step of the arm (5.2a), the timing law
        at rest."""
        L = self.layout
        x = np.zeros(L.n_timing)
        x[L.arm] = x_arm
        w = np.zeros(self.ocp.nu)
        w[:L.n] = u
        return self.ocp.model.kernel.step(x, w, tau)[L.arm]

    def _stale_force(self, f: list[float], record: list[float]) -> bool:
        """Whether the measured force ``f`` [N] is a stale sample: the same nonzero force as
        the sample before, not held (a sensor that delivers nothing new holds its output; a
        real contact force on a moving, sampled arm, and the sensor's noise, never repeat
        exactly)."""
        return record[0] == 0.0 and any(f) and f == record[1:1 + self.layout.m]

    def _contact_lost(self, contact: list[float]) -> bool:
        """Whether the contact record (ContactAntiWindup) has a contact seen and the
        low-passed force below CONTACT_FORCE_FRACTION F_d since."""
        if not contact:
            return False
        a = self.ocp.admittance
        return contact[1] > 0.5 and contact[0] < CONTACT_FORCE_FRACTION * a.desired_force_N

    # -- the estimated velocity's lag ---------------------------------------------------
    def _velocity_at_sample(self, x0: list[float], record: list[float], tau_prev) -> None:
        """The difference quotient (q_k - q_{k-1}) / delta (Sec. 5.2.1) is the mean velocity
        over the last period, half a period late: add the model's own difference between the
        velocity at t_k and that mean, from the last sample's (q, q') with the input applied
        since and the contact torque held (5.2a). x0's q' is changed in place; nothing is done
        before a previous sample exists."""
        L = self.layout
        n, m = L.n, L.m
        x_prev, u_prev = record[1 + m:1 + m + 2 * n], record[1 + m + 2 * n:1 + m + 3 * n]
        tau = tau_prev if np.isfinite(tau_prev).all() else np.zeros(n)
        if not (all(map(math.isfinite, x_prev)) and all(map(math.isfinite, u_prev))):
            return
        x_next = self._arm_step(x_prev, u_prev, tau).tolist()
        delta = self.ocp.s.period_s
        for i in range(n):
            x0[n + i] += x_next[n + i] - (x_next[i] - x_prev[i]) / delta

    # -- sensor faults ----------------------------------------------------------------------
    def _plausible_force(self, t: float, f: list[float], J, x_arm: list[float],
                         record: list[float], contact_torque: list[float] | None = None
                         ) -> tuple[list[float], bool, bool]:
        """(the force to use [N], whether it is held, whether the arm's motion showed the
        measurement wrong): the measured ``f``, or the last plausible force of ``record``
        while ``f`` has jumped into the implausible range (_implausible) from a force within it:
        for one sample on the jump alone, then while the arm's motion since the last sample
        fits the held force better than the measured one, for at most MAX_SENSOR_FAULT_S.
        The test: the model's step (5.2a) under either force over the period before the one
        the measurement was taken at (delay_steps samples ago: the motion it caused is the
        one of then), from that sample's (q, q') with the input applied then, against the
        (q, q') that followed: a real force moves the arm (an impact on a stiff wall is
        confirmed one sample late), a sensor's spike does not. ``contact_torque``: J^T f
        when the caller has it."""
        L = self.layout
        n, m = L.n, L.m
        held, last = int(record[0]), record[1:1 + m]
        if not (all_finite(f, last) and held < self._max_fault_samples):
            return f, False, False
        if not self._implausible(J, f, contact_torque):
            return f, False, False
        if held == 0:  # a jump into the implausible range: held until the motion tells
            if self._implausible(J, last):
                return f, False, False
            return last, True, False
        d, row = self._sensor_delay, 3 * n
        start = 1 + m + d * row  # the sample k - d - 1: (q, q', u)
        x_prev, u_prev = record[start:start + 2 * n], record[start + 2 * n:start + row]
        after = x_arm if d == 0 else record[start - row:start - row + 2 * n]  # k - d
        if all(map(math.isfinite, x_prev + u_prev + list(after))):
            J_arr = np.asarray(J, dtype=float)
            now = np.asarray(after)
            miss_held = np.abs(self._arm_step(x_prev, u_prev, J_arr.T @ np.asarray(last))
                               - now).sum()
            miss_measured = np.abs(self._arm_step(x_prev, u_prev, J_arr.T @ np.asarray(f))
                                   - now).sum()
            if miss_measured < miss_held:  # the arm moved as the measured force moves it
                return f, False, False
        if held == 1:
            log.warning("implausible measured force %s N at t=%.4f: the arm's motion does not "
                        "show it, a sensor fault: holding %s N", np.round(f, 1).tolist(), t,
                        np.round(last, 1).tolist())
        return last, True, True

    def _implausible(self, J, f: list[float], contact_torque: list[float] | None = None
                     ) -> bool:
        """Whether the force ``f`` [N] on the tool is beyond SENSOR_FAULT_TORQUE_RATIO times
        what the torque bounds hold, or beyond SENSOR_FAULT_FORCE_FRACTION F_d
        (``contact_torque``: J^T f when the caller has it)."""
        if self._fault_force_N is not None and math.hypot(*f) > self._fault_force_N:
            return True
        return (torque_ratio(J, f, self._u_bound_list, contact_torque)
                > SENSOR_FAULT_TORQUE_RATIO)

    def _sensor_record(self, held: bool, record: list[float], f: list[float],
                       x_arm: list[float], u: np.ndarray) -> list[float]:
        """The record for the next sample: [samples held so far, the last plausible force,
        this sample's (q, q', u), then the older samples' but the oldest]."""
        m, row = self.layout.m, 3 * self.layout.n
        history = [*x_arm, *u.tolist(), *record[1 + m:len(record) - row]]
        if held:
            return [record[0] + 1.0, *record[1:1 + m], *history]
        return [0.0, *f, *history]

    # -- delay compensation (Sec. 2.3.2) --------------------------------------------------
    def _compensate(self, f_meas: np.ndarray, y_now: np.ndarray, Y: np.ndarray, theta: float,
                    x_now: np.ndarray | None = None, p_held: np.ndarray | None = None,
                    d: np.ndarray | None = None):
        """Force now from the force d samples ago, moved along the environment model by the
        tool's displacement over the delay, f + k^ d d^T (y~_k - y_{k-d}) (force on the tool:
        opposite to d as the tool moves into the surface). ``force_shift``: y~_k the measured
        tool position (stored positions). ``forward_simulation`` (Sec. 2.3.2): y~_k = h(x~_k),
        x~ the arm model forward-simulated from the stored state x_{k-d} with the stored
        inputs u_{k-d}..u_{k-1} (the held contact torque of the last solve's parameters
        ``p_held``, default none); the buffer's newest row gets u_k once it is known
        (record_input). ``d``: d(theta) when the caller has it."""
        if self._delay == 0 or self._k_hat is None:
            return f_meas, Y
        ocp, L = self.ocp, self.layout
        if d is None:
            d = ocp.direction(theta)
        Y_next = np.empty_like(Y)  # newest first: the row of now, then all but the oldest
        Y_next[1:] = Y[:-1]
        if self._delay_method == "forward_simulation":
            arm, n = L.arm, L.n  # the row's (q, v), then u
            tau = np.zeros(n) if p_held is None else p_held[L.tau]
            y_old = y_pred = ocp.tool_position(Y[-1, L.q])
            inputs = Y[::-1, 2 * n:]  # oldest first: u_{k-d}, ..., u_{k-1}
            if np.isfinite(inputs).all():  # (after a cold start: no inputs stored yet)
                # the stored (q, q'), theta = theta' = 0 and the timing input 0, as ocp.step
                # has them, through the compiled step of the arm (5.2a) and timing law (2.15)
                # alone (ocp/model.py's discrete without the admittance rows: y~ needs q)
                x = np.zeros(L.n_timing)
                x[arm] = Y[-1, arm]
                x = ocp.model.kernel.arm_steps(x, inputs, tau)
                y_pred = ocp.tool_position(x[L.q])
            Y_next[0, arm] = x_now[arm]
            Y_next[0, 2 * n:] = np.nan
        else:
            y_old, y_pred = Y[-1], y_now
            Y_next[0] = y_now
        shift, k_hat = float(d @ (y_pred - y_old)), self._k_hat
        # f - (k^ d) d^T (y~_k - y_{k-d}) entry by entry, numpy's order of the operations
        f = np.array([fi - k_hat * di * shift
                      for fi, di in zip(f_meas.tolist(), d.tolist(), strict=True)])
        return f, Y_next

    def _record_input(self, Y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """forward_simulation: the input applied from the newest buffered state."""
        if self._delay and self._delay_method == "forward_simulation":
            Y = Y.copy()
            Y[0, 2 * self.layout.n:] = u
        return Y

    # -- the update -------------------------------------------------------------------------
    def compute(self, t, x_est, f_meas, ref, extra):
        ocp, L = self.ocp, self.layout
        n, ith = L.n, L.theta
        # The sample's small vectors in Python floats (fewer numpy calls), arrays for the solver.
        warm, plan_left = extra[:2].tolist()
        warm, plan_left = warm > 0.5, round(plan_left)  # round: an int
        sx, sw, sy, sp, sc = self._parts
        X_prev = extra[sx].reshape(ocp.N + 1, ocp.nx)
        W_prev = extra[sw].reshape(ocp.N, ocp.nu)
        # x_0 = (q, v_est, theta, theta' [, gamma, gamma']) (4.41b-d), the virtual states the
        # previous plan's prediction for t_k (or the reference after a cold start), viable
        virtual = ocp.viable_virtual_list((extra[self._virtual0] if warm
                                           else ref[: L.n_virtual]).tolist())
        x0 = x_est.tolist() + virtual
        record = extra[self._sensor].tolist()
        if self._lag_compensation:
            self._velocity_at_sample(x0, record, extra[sp][:n])
        theta0 = x0[ith]
        tool = ocp.tool_terms(x0[:n], theta0, self._needs_position)  # h(q_0), J(q_0), d
        f_raw = f_meas.tolist()
        J = tool[1]
        # J^T f of the measured force (5.2a), an array J's product once: the sensor test's
        # and (when that force is used as measured) the parameters'
        tau_raw = None if isinstance(J, list) else (J.T @ np.array(f_raw)).tolist()
        f_used, held, sensor_fault = self._plausible_force(t, f_raw, J, x0[:2 * n], record,
                                                           tau_raw)
        if held:
            f_meas = np.array(f_used)
        Y = None
        if self._delay:
            Y = extra[sy].reshape(self._delay, self._row)
            if not warm:
                Y = np.tile(tool[0] if self._delay_method != "forward_simulation" else
                            x0[:2 * n] + [np.nan] * n, (self._delay, 1))
            f_meas, Y = self._compensate(f_meas, np.array(tool[0]), Y, theta0, x0,
                                         extra[sp], np.array(tool[2]))
        f = f_meas.tolist()
        p = ocp.parameter_list(theta0, f, self.gamma_reference, tool,
                               None if held or self._delay else tau_raw)
        if self._tau_gain < 1.0:
            tau_prev = extra[sp][:n].tolist()
            if all(map(math.isfinite, tau_prev)):
                # the held contact torque (5.2a) low-passed over the delay (admittance.py)
                g = 1.0 - self._tau_gain
                for i in range(n):
                    p[i] += g * (tau_prev[i] - p[i])
        contact = self._contact_anti_windup(extra[sc].tolist(), x0, p, tool[0], tool[2])
        finite = all_finite(x0, f)
        x0_list, x0, p = x0, np.array(x0), np.array(p)
        if warm:
            X_guess, W_guess = X_prev, W_prev
        else:
            X_guess, W_guess = self._cold_guess(x0, p, record)
        sol, status, ok = None, "injected solver_failure fault", False
        if not finite:
            status = "non-finite measurement"
        elif not (self.solver_failure_windows
                  and any(a <= t < b for a, b in self.solver_failure_windows)):
            try:
                sol = self.solver.solve(x0, p, X_guess, W_guess, cold=not warm)
                status = sol.status
                ok = sol.ok and all_finite(sol.W, sol.X)
                if ok:
                    # The plan for t_{k+1} starts at the predicted x_1; the last input repeats.
                    X_next, W_next = self.solver.shift(sol.X, sol.W, p)
            except Exception as e:  # a solver failure never crashes the simulation
                status, ok = f"raised {type(e).__name__}: {e}", False
        if ok:
            w0 = sol.W[0].tolist()
            u = np.array([lo if w < lo else (hi if w > hi else w)  # np.clip (4.41g)
                          for w, (lo, hi) in zip(w0, self._u_bounds, strict=False)])
            timing_input = w0[n]
            plan_left = ocp.N - 1
            reference = np.array(x0_list[ith:] + [0.0] * (4 - L.n_virtual))
        else:
            reference = np.zeros(4)
            # One warning a streak of failures (the first); all are counted in diagnostics.
            log.log(logging.WARNING if warm or t == 0.0 else logging.DEBUG,
                    "NMPC solve failed at t=%.4f (%s): fallback (%s)", t, status,
                    "previous plan" if plan_left > 0 else "braking")
            v = np.nan_to_num(x_est[L.v], nan=0.0)
            slow = bool(np.all(np.abs(v) <= PLAN_FALLBACK_VELOCITY_FRACTION * self._v_bound))
            # The plan's inputs hold the measured force (Remark 5.1): not replayed while
            # that force is a held sensor fault, a stale sample or a lost contact.
            stale = self._stale_force(f_raw, record) or self._contact_lost(contact)
            if plan_left > 0 and slow and not (held or stale):  # the last plan, shifted
                u = np.clip(W_prev[0, :n], ocp.w_lower[:n], ocp.w_upper[:n])
                timing_input = float(W_prev[0, n])
                X_next, W_next = ocp.shift(X_prev, W_prev, p)
                plan_left -= 1
            else:  # then brake to rest inside the torque bounds, holding the contact
                q = np.nan_to_num(x_est[L.q], nan=0.0)
                # no hold of a force that is not there (stale, lost): the brake alone
                hold = np.zeros(n) if stale else self._held_torque(tool[1], f)
                u = braking_torque(v, hold, p[L.tau],
                                   ocp.robot.mass_matrix(q), ocp.s.period_s, self._v_bound,
                                   self._u_bound)
                timing_input = 0.0
                plan_left = 0
                X_next, W_next = X_prev, W_prev
            if np.all(np.isfinite(x_est)):
                reference[: L.n_virtual] = self._contact_virtual_state(
                    ocp.fallback_virtual_state(x_est, theta0), contact)
            else:  # nothing to re-initialize from: keep the virtual states
                reference[: L.n_virtual] = virtual
        info = {"ok": ok, "cost": sol.cost if ok else np.nan,
                "iterations": sol.iterations if sol is not None else 0,
                "feedback_time": self.solver.last_feedback_s,
                "qp_path": self.solver.last_qp_path,
                "sensor_fault": sensor_fault,
                "timing_input": timing_input}  # v_k of (2.15), applied with u_k (plots)
        # Not warm after a failure: the next sample starts from the re-initialized virtual
        # states (the reference output) with a cold solve.
        sensor = self._sensor_record(held, record, f_raw, x0_list[:2 * n], u)
        return u, reference, self._pack(ok, plan_left, X_next, W_next,
                                        self._record_input(Y, u), p, contact, sensor), info
