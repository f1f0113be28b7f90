"""Collision-free MPC with big-M obstacle avoidance (thesis (6.14), (6.15), Appendix B).

Solver choice: the problem (6.15) with the stage cost ``J_k = ||W (x(k) - x_goal)||_1 +
r ||u(k)||_1`` is a mixed-integer *linear* program. We solve it with ``scipy.optimize.milp``
(HiGHS branch-and-cut, open source, shipped with SciPy). Drake's ``MixedIntegerBranchAndBound``
would also work but is a plain branch-and-bound around an LP/QP solver without cuts or presolve
and is much slower on these ~10^2-binary problems; Drake's fast MI solvers (Gurobi, Mosek) need
licences. The 1-norm cost keeps the problem an MILP exactly as written in (6.15).

Avoidance of a polytope ``P = {x : H x <= h}`` with rows ``i = 1..r`` (Appendix B, (B.2)):

    -H_i x(k) <= -h_i - eps + M_i b_{k,i},   sum_i b_{k,i} <= r - 1,   b_{k,i} ∈ {0, 1},

i.e. at least one face of ``P`` separates ``x(k)`` (by the margin ``eps``). ``M_i`` is the
smallest valid constant over the state box: ``M_i = h_i + eps - min_{x ∈ X} H_i x``. (The thesis
writes (B.2b) as ``-x <= x_max + M b_2``; the consistent form is ``-x <= -x_max + M b_2``.)
The constraint is imposed on the predicted states ``x(1) .. x(N)``; ``x(0)`` is measured.
The terminal set ``Ω`` of (6.14c) is taken as ``X``.

Staying in a union of polytopes ``C = ∪_i C_i`` (the safe set of
:func:`~mpfc_drake.safety.inevitable.exact_inevitable_set`, i.e. avoiding the exact inevitable set
``X \\ C`` — not a hull) is the disjunction ``G_i x(k) <= g_i + M_i (1 - d_{k,i})``,
``sum_i d_{k,i} = 1``, ``M_i = max_X G_i x - g_i``. ``C`` is controlled invariant, so from any
``x(0)`` with a feasible plan the shifted plan extended by an input that keeps ``x(N)`` in ``C``
is feasible at the next step: the MPC is recursively feasible for every horizon ``N >= 1``.

With ``keep_in_last_only`` only ``x(N) ∈ C`` is imposed and ``x(1..N-1)`` avoid ``S`` (pass
``avoid=[S]``): still recursively feasible (the shifted plan ends in ``C`` again, being invariant)
and safe (every ``x(k)`` can reach ``C`` off ``S``), with ``|pieces|`` instead of ``N |pieces|``
binaries; used for the 4-state robot's ~100 pieces.

Goal tracking: ``N`` constrained steps are followed by a *tail* of ``T`` steps on which only
``X``, ``U`` and the dynamics hold (no binaries): it is an LP terminal cost, the obstacle-free
cost-to-go of ``x(N)``; the tail's last state error counts ``REST_STEPS`` more steps (held at
rest), so that a slow axis (link 2, ``B = 0.0016``) does not find standing still cheaper than
a move that outlasts the tail. Without the tail a short horizon stalls (with ``N = 1`` the
position cost does not depend on ``u(0)`` at all): without it the MPC stops at 0.686 m.
The targets may differ per predicted step (:func:`simulate` with a ``reference`` route of
:mod:`.plan`): the 4-state robot's tail then follows a route around the product obstacle that the
obstacle-free tail cannot see. Targets enter the cost only, never the constraints.

Numerics: HiGHS's presolve has declared a feasible step infeasible when ``x(0)`` lies 2e-7 inside
``C`` (seen on a link-1 campaign start); a step reported infeasible is therefore solved once more
without presolve before it counts as infeasible.

A step that hits the 30 s time limit uses the best plan found by then (it satisfies every
constraint, only its cost may be higher); with none found it counts as infeasible.

Closed loop: if a step's MILP is infeasible, the fallback input is the next input of the last
feasible plan (shifted plan, typically braking), and ``0`` once that plan is used up; the step is
recorded as infeasible and the simulation continues. With a route and a ``replan`` callback, a
state more than ``REPLAN_TOL`` off its route gets a new route from that state (counted).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.geometry.optimization import HPolyhedron
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, vstack

from mpfc_drake.safety.inevitable import LinearSafetyProblem

#: Separation margin of the big-M constraints in state units (m, m/s).
EPS = 1e-5


#: Steps of the obstacle-free LP tail that acts as terminal cost (2.5 s at 0.05 s).
TAIL = 50
#: Extra steps [-] for which the tail's last state error is counted (a 5 s rest phase at 0.05 s).
REST_STEPS = 100
#: Deviation [state units, max-norm] of the closed loop from its route that triggers a re-plan;
#: an MPC that can follow its route does so to ~1e-15.
REPLAN_TOL = 1e-6
#: Most re-plans per closed loop (each is a few MILPs over the whole run).
MAX_REPLANS = 10


@dataclass
class MpcResult:
    """Closed-loop trajectory: ``x`` (steps+1, n), ``u`` (steps, m), ``feasible`` (steps,);
    ``replans``: routes planned anew during the loop (:func:`simulate`'s ``replan``)."""

    x: np.ndarray
    u: np.ndarray
    feasible: np.ndarray
    replans: int = 0

    def collisions(self, obstacle: HPolyhedron, tol: float = 1e-9) -> int:
        """Number of samples in the *closed* obstacle (faces included, up to ``tol``)."""
        return int(np.sum(np.all(self.x @ obstacle.A().T <= obstacle.b() + tol, axis=1)))

    def outside(self, x_lower: np.ndarray, x_upper: np.ndarray, tol: float = 1e-9) -> int:
        """Number of samples outside the state box ``X`` (by more than ``tol``)."""
        bad = np.any((self.x < x_lower - tol) | (self.x > x_upper + tol), axis=1)
        return int(np.sum(bad))


def big_m_rows(
    poly: HPolyhedron, x_lower: np.ndarray, x_upper: np.ndarray, eps: float = EPS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(G, g, M)`` of ``-H x - M ∘ b <= -(h + eps)``, ``M = h + eps - min_X H x``.  # (B.2)"""
    h_mat, h = poly.A(), poly.b()
    min_hx = np.minimum(h_mat * x_lower, h_mat * x_upper).sum(axis=1)
    return -h_mat, -(h + eps), h + eps - min_hx


def _max_over_box(g_mat: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``max_{lo <= x <= hi} G_r x`` for every row ``r``."""
    return np.maximum(g_mat * lo, g_mat * hi).sum(axis=1)


class CollisionFreeMpc:
    """MILP (6.15) avoiding the polytopes ``avoid`` and staying in the union ``keep_in``.

    Cost ``sum_{k=1}^{N+T} ||W (x(k) - x_goal)||_1 + r ||u(k-1)||_1`` with the constrained
    horizon ``N`` and the LP tail ``T`` (terminal cost); ``W = diag(weights)``, default all 1.
    """

    def __init__(
        self,
        problem: LinearSafetyProblem,
        avoid: Sequence[HPolyhedron],
        horizon: int,
        weights: Sequence[float] | None = None,
        input_weight: float = 1e-3,
        keep_in: Sequence[HPolyhedron] | None = None,
        tail: int = TAIL,
        rest_steps: int = REST_STEPS,
        keep_in_last_only: bool = False,
    ) -> None:
        self.p, self.avoid, self.horizon = problem, list(avoid), int(horizon)
        self.keep_in = list(keep_in) if keep_in else []
        self.keep_in_last_only = bool(keep_in_last_only)
        self.tail, self.rest_steps = int(tail), int(rest_steps)
        self.n, self.m = problem.B.shape
        self.w = np.ones(self.n) if weights is None else np.asarray(weights, float)
        self.r = float(input_weight)
        self._build()

    def _build(self) -> None:
        """Assemble the constant matrices; only ``x0`` and the goal enter the bounds."""
        n, m, hz, p = self.n, self.m, self.horizon, self.p
        tt = hz + self.tail  # all predicted steps
        nu, nx = tt * m, tt * n
        rows = [len(poly.b()) for poly in self.avoid]
        n_keep = len(self.keep_in)
        keep_steps = [hz - 1] if self.keep_in_last_only else list(range(hz))
        nb = hz * sum(rows) + len(keep_steps) * n_keep
        # variables z = [u (tt m), x(1..tt) (tt n), t_x (tt n), t_u (tt m), b (nb)]
        self.nvar = 2 * (nu + nx) + nb
        i_x, i_tx, i_tu, i_b = nu, nu + nx, nu + 2 * nx, 2 * (nu + nx)
        eye_x = np.eye(nx)
        # (6.15b): x(k+1) - A x(k) - B u(k) = 0 (k >= 1); x(1) - B u(0) = A x0
        dyn = np.zeros((nx, self.nvar))
        dyn[:, :nu] = np.kron(np.eye(tt), -p.B)
        dyn[:, i_x : i_x + nx] = eye_x - np.kron(np.eye(tt, k=-1), p.A)
        # 1-norm epigraph: ±(x - goal) - t_x <= 0, ±u - t_u <= 0
        epi = np.zeros((2 * (nx + nu), self.nvar))
        epi[:nx, i_x : i_x + nx], epi[:nx, i_tx : i_tx + nx] = eye_x, -eye_x
        epi[nx : 2 * nx, i_x : i_x + nx], epi[nx : 2 * nx, i_tx : i_tx + nx] = -eye_x, -eye_x
        epi[2 * nx : 2 * nx + nu, :nu] = np.eye(nu)
        epi[2 * nx : 2 * nx + nu, i_tu : i_tu + nu] = -np.eye(nu)
        epi[2 * nx + nu :, :nu], epi[2 * nx + nu :, i_tu : i_tu + nu] = -np.eye(nu), -np.eye(nu)
        blocks, rhs = [], []  # inequality rows  blk z <= rhs (after dyn and epi)
        col = i_b
        # (6.15e) big-M disjunctions for each avoided polytope and k = 1..hz
        for poly, r in zip(self.avoid, rows, strict=True):
            g_mat, g, big_m = big_m_rows(poly, p.x_lower, p.x_upper)
            for k in range(hz):
                blk = np.zeros((r + 1, self.nvar))
                blk[:r, i_x + k * n : i_x + (k + 1) * n] = g_mat
                blk[np.arange(r), col + np.arange(r)] = -big_m  # (B.2a-d)
                blk[r, col : col + r] = 1.0  # (B.2e)
                blocks.append(blk)
                rhs.append(np.append(g, r - 1.0))
                col += r
        # x(k) ∈ ∪_i keep_in[i] for k = 1..hz or k = hz only (one binary per piece, one selected)
        for k in keep_steps:
            sel = np.zeros((2, self.nvar))
            for piece in self.keep_in:
                g_mat, g = piece.A(), piece.b()
                big_m = np.maximum(_max_over_box(g_mat, p.x_lower, p.x_upper) - g, 0.0)
                blk = np.zeros((g.size, self.nvar))
                blk[:, i_x + k * n : i_x + (k + 1) * n] = g_mat
                blk[:, col] = big_m
                blocks.append(blk)
                rhs.append(g + big_m)
                sel[0, col], sel[1, col] = 1.0, -1.0
                col += 1
            if self.keep_in:
                blocks.append(sel)
                rhs.append(np.array([1.0, -1.0]))
        mats = [coo_matrix(dyn), coo_matrix(epi)] + [coo_matrix(b) for b in blocks]
        self._a = vstack(mats).tocsr()
        self._bm_ub = np.concatenate(rhs) if rhs else np.zeros(0)
        self._cost = np.zeros(self.nvar)
        self._cost[i_tx : i_tx + nx] = np.tile(self.w, tt)  # (6.14a), J_k
        self._cost[i_tx + nx - n : i_tx + nx] *= 1 + self.rest_steps  # held at rest afterwards
        self._cost[i_tu : i_tu + nu] = self.r
        lo = np.concatenate(
            [np.tile(p.u_lower, tt), np.tile(p.x_lower, tt), np.zeros(nx + nu + nb)]
        )
        hi = np.concatenate(
            [np.tile(p.u_upper, tt), np.tile(p.x_upper, tt), np.full(nx + nu, np.inf), np.ones(nb)]
        )  # (6.15d), (6.15f)
        self._bounds = Bounds(lo, hi)
        self._integrality = np.concatenate([np.zeros(self.nvar - nb), np.ones(nb)])
        self._slices = (slice(0, hz * m), slice(i_x, i_x + hz * n))
        self._tt = tt

    def solve(self, x0: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Optimal ``(u (N, m), x (N, n))`` from ``x0`` or ``None`` if (6.15) is infeasible.

        ``goal``: one state ``(n,)`` or a target per predicted step ``(N + T, n)``.
        """
        hz, n, tt = self.horizon, self.n, self._tt
        dyn_rhs = np.zeros(tt * n)
        dyn_rhs[:n] = self.p.A @ np.asarray(x0, float)  # (6.15c)
        goal = np.asarray(goal, float)
        goal_t = goal.ravel() if goal.ndim == 2 else np.tile(goal, tt)
        epi_ub = np.concatenate([goal_t, -goal_t, np.zeros(2 * tt * self.m)])
        lb = np.concatenate([dyn_rhs, np.full(epi_ub.size + self._bm_ub.size, -np.inf)])
        ub = np.concatenate([dyn_rhs, epi_ub, self._bm_ub])
        kwargs = dict(
            constraints=LinearConstraint(self._a, lb, ub),
            integrality=self._integrality,
            bounds=self._bounds,
        )
        res = milp(self._cost, options={"time_limit": 30.0}, **kwargs)
        if res.status == 2:  # HiGHS's presolve can misjudge a feasible MILP at C's boundary
            res = milp(self._cost, options={"time_limit": 30.0, "presolve": False}, **kwargs)
        if res.status not in (0, 1) or res.x is None:  # 1: time limit, the best plan found
            return None
        su, sx = self._slices
        return res.x[su].reshape(hz, self.m), res.x[sx].reshape(hz, n)


def targets(reference: np.ndarray, goal: np.ndarray, t: int, count: int) -> np.ndarray:
    """``reference[t+1 .. t+count]`` (planned states, ``reference[0] = x(0)``), then the goal."""
    rows = reference[t + 1 : t + 1 + count]
    return np.vstack([rows, np.tile(goal, (count - len(rows), 1))])


def _route_state(route: np.ndarray, goal: np.ndarray, j: int) -> np.ndarray:
    """``route[j]``, the goal after the route's end."""
    return route[j] if j < len(route) else goal


def simulate(
    mpc: CollisionFreeMpc,
    x0: Sequence[float],
    goal: Sequence[float],
    steps: int,
    reference: np.ndarray | None = None,
    replan: Callable[[np.ndarray], np.ndarray | None] | None = None,
) -> MpcResult:
    """Receding-horizon closed loop on the nominal model (6.1) with the documented fallback.

    With a ``reference`` (planned states from ``x0``, :func:`.plan.reference`) predicted step
    ``k`` at time ``t`` is drawn to ``reference[t + k]`` (the goal after its end), else to the goal.
    ``replan(x)``: a new route from ``x`` (or ``None``); called when the state is more than
    ``REPLAN_TOL`` off its route (the MPC could not follow it: it would lag or stall), at most
    ``MAX_REPLANS`` times and not again after a ``None``. Without a deviation nothing changes.
    """
    p = mpc.p
    goal = np.asarray(goal, float)
    count = mpc.horizon + mpc.tail
    x = np.zeros((steps + 1, mpc.n))
    u = np.zeros((steps, mpc.m))
    feasible = np.zeros(steps, dtype=bool)
    x[0] = np.asarray(x0, float)
    plan: list[np.ndarray] = []
    route, start, replans = reference, 0, 0  # route[j] is the state planned for time start + j
    can_replan = replan is not None
    for k in range(steps):
        if route is not None and can_replan and replans < MAX_REPLANS:
            if np.max(np.abs(x[k] - _route_state(route, goal, k - start))) > REPLAN_TOL:
                new = replan(x[k])
                if new is None:
                    can_replan = False
                else:
                    route, start, replans = new, k, replans + 1
        sol = mpc.solve(x[k], goal if route is None else targets(route, goal, k - start, count))
        if sol is not None:
            feasible[k] = True
            plan = list(sol[0])
        u[k] = np.clip(plan.pop(0) if plan else np.zeros(mpc.m), p.u_lower, p.u_upper)
        x[k + 1] = p.A @ x[k] + p.B @ u[k]  # (6.1)
    return MpcResult(x=x, u=u, feasible=feasible, replans=replans)
