"""Long-horizon safe plans of (6.1): one MILP over the whole horizon (beyond the thesis).

A plan ``u(0..K-1) ∈ U`` keeps ``x(1..K)`` in ``X`` and off the closed obstacle ``S`` (margin
``EPS``, big-M (B.2) on the faces of ``S`` that a state of ``X`` can be beyond) and, optionally,

- ends at rest (``A x(K) = x(K)``: ``u = 0`` holds it for ever), the *truly safe* oracle;
- ends at the goal (``x(K) = x_goal``): the *reachable* oracle;
- minimises ``sum_k ||x(k) - x_goal||_1``: the reference that the MPC's tail tracks.

The reference is first planned relaxed (``S`` checked every ``REFERENCE_EVERY`` steps) and kept
if it is :func:`exactly_safe`; else it is the exact :func:`time_optimal_route` (earliest arrival
by bisection on the reachable oracle), which also serves the closed loop's re-plans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, vstack

from mpfc_drake.safety import product
from mpfc_drake.safety.inevitable import LinearSafetyProblem
from mpfc_drake.safety.mpc import REST_STEPS, CollisionFreeMpc, MpcResult, big_m_rows, simulate

#: Wall-time limit [s] of one oracle MILP (a time-out without a plan counts as "no plan").
TIME_LIMIT_S = 30.0
#: Wall-time limit [s] of a reference plan (the best plan found by then is used).
REFERENCE_TIME_LIMIT_S = 5.0
#: Spacing [steps] of a reference's obstacle checkpoints: at most 0.2 m/s x 0.05 s x 4 = 0.04 m
#: between two, so a reference cannot jump across a 0.04 m band (closed, margin EPS) unseen.
REFERENCE_EVERY = 4
ENDS = ("free", "rest", "goal")


@dataclass
class Plan:
    """``feasible`` and, if so, the planned states ``x`` (K+1, n) from ``x(0)``."""

    feasible: bool
    x: np.ndarray | None = None


def safe_plan(
    problem: LinearSafetyProblem,
    x0: np.ndarray,
    steps: int,
    end: str = "free",
    goal: np.ndarray | None = None,
    time_limit_s: float = TIME_LIMIT_S,
    every: int = 1,
    final_weight: float | None = None,
) -> Plan:
    """A plan of ``steps`` steps from ``x0`` (see the module doc).

    ``final_weight`` given: minimise ``sum_k ||x(k) - goal||_1`` with ``x(K)``'s error counted
    ``final_weight`` times (to a relative gap of 1 %); else a pure feasibility problem. ``every``:
    keep off ``S`` at every ``every``-th step (and the last) only, a relaxation for references.
    """
    if end not in ENDS:
        raise ValueError(f"end: must be one of {', '.join(ENDS)}, got {end!r}")
    a, b = problem.A, problem.B
    n, m = b.shape
    nu, nx = steps * m, steps * n
    g_mat, g, big_m = big_m_rows(problem.obstacle, problem.x_lower, problem.x_upper)
    r = g.size
    checks = sorted({*range(every - 1, steps, every), steps - 1})  # steps that keep off S
    nb = len(checks) * r
    with_cost = final_weight is not None
    nt = nx if with_cost else 0
    nvar = nu + nx + nt + nb
    i_b = nu + nx + nt
    dyn = np.zeros((nx, nvar))
    dyn[:, :nu] = np.kron(np.eye(steps), -b)
    dyn[:, nu : nu + nx] = np.eye(nx) - np.kron(np.eye(steps, k=-1), a)
    dyn_rhs = np.zeros(nx)
    dyn_rhs[:n] = a @ np.asarray(x0, float)  # (6.1)
    rows, lo, hi = [coo_matrix(dyn)], [dyn_rhs], [dyn_rhs]
    last = np.zeros((n, nvar))
    if end == "rest":
        last[:, nu + nx - n : nu + nx] = a - np.eye(n)
        rows.append(coo_matrix(last))
        lo.append(np.zeros(n))
        hi.append(np.zeros(n))
    elif end == "goal":
        last[:, nu + nx - n : nu + nx] = np.eye(n)
        rows.append(coo_matrix(last))
        lo.append(np.asarray(goal, float))
        hi.append(np.asarray(goal, float))
    cost = np.zeros(nvar)
    if with_cost:  # ±(x - goal) <= t
        goal_t = np.tile(np.asarray(goal, float), steps)
        for sign in (1.0, -1.0):
            epi = np.zeros((nx, nvar))
            epi[:, nu : nu + nx], epi[:, nu + nx : i_b] = sign * np.eye(nx), -np.eye(nx)
            rows.append(coo_matrix(epi))
            lo.append(np.full(nx, -np.inf))
            hi.append(sign * goal_t)
        cost[nu + nx : i_b] = 1.0
        cost[i_b - n : i_b] = final_weight
    if r:
        for j, k in enumerate(checks):
            blk = np.zeros((r + 1, nvar))
            blk[:r, nu + k * n : nu + (k + 1) * n] = g_mat
            blk[np.arange(r), i_b + j * r + np.arange(r)] = -big_m  # (B.2)
            blk[r, i_b + j * r : i_b + (j + 1) * r] = 1.0
            rows.append(coo_matrix(blk))
            lo.append(np.full(r + 1, -np.inf))
            hi.append(np.append(g, r - 1.0))
    bounds = Bounds(
        np.concatenate(
            [np.tile(problem.u_lower, steps), np.tile(problem.x_lower, steps), np.zeros(nt + nb)]
        ),
        np.concatenate(
            [
                np.tile(problem.u_upper, steps),
                np.tile(problem.x_upper, steps),
                np.full(nt, np.inf),
                np.ones(nb),
            ]
        ),
    )
    res = milp(
        cost,
        constraints=LinearConstraint(vstack(rows).tocsr(), np.concatenate(lo), np.concatenate(hi)),
        integrality=np.concatenate([np.zeros(nvar - nb), np.ones(nb)]),
        bounds=bounds,
        options={"time_limit": time_limit_s, **({"mip_rel_gap": 1e-2} if with_cost else {})},
    )
    if res.x is None:
        return Plan(False)
    xs = np.vstack([np.asarray(x0, float), res.x[nu : nu + nx].reshape(steps, n)])
    return Plan(True, xs)


def needs_reference(problem: LinearSafetyProblem) -> bool:
    """True for two decoupled subsystems with a product obstacle (the 4-state robot).

    There ``S = S_1 × S_2`` blocks a link only while the other is in its band, so the way to a
    goal can be a detour (link 2 leaves its band, link 1 crosses, link 2 returns) that the MPC's
    obstacle-free LP tail does not see: it waits in front of the band for ever. A single link's
    band covers every velocity: ``X \\ S`` falls apart into the sides of the band, and within one
    side the LP tail is the right cost-to-go (link 1 and 2 reach every same-side goal).
    """
    return product.split(problem) is not None


def exactly_safe(problem: LinearSafetyProblem, xs: np.ndarray, tol: float = 1e-6) -> bool:
    """True iff every state ``xs[1:]`` is in ``X`` and off ``S`` by the MPC's margin ``EPS``
    (up to ``tol``, HiGHS's MIP feasibility tolerance): the constraints of an every-step plan."""
    g_mat, g, _ = big_m_rows(problem.obstacle, problem.x_lower, problem.x_upper)
    x = np.asarray(xs, float)[1:]
    in_x = np.all((x >= problem.x_lower - tol) & (x <= problem.x_upper + tol))
    off_s = np.all(np.min(x @ g_mat.T - g, axis=1) <= tol) if g.size else True  # (B.2)
    return bool(in_x and off_s)


def earliest_arrival(
    problem: LinearSafetyProblem,
    x0: np.ndarray,
    goal: np.ndarray,
    steps: int,
    time_limit_s: float = REFERENCE_TIME_LIMIT_S,
) -> tuple[int, Plan] | None:
    """``(K*, plan)``: the fewest steps ``K* <= steps`` of an exact plan (every step in ``X``, off
    ``S``) ending at the rest goal, by bisection on the reachable oracle; ``None`` if none.

    Monotone in ``K`` because the goal is an equilibrium (``u = 0`` holds it). A probe that times
    out counts as "no plan", so ``K*`` may come out late, never early.
    """
    best = safe_plan(problem, x0, steps, "goal", goal, time_limit_s)
    if not best.feasible:
        return None
    lo, hi = 1, steps  # a plan of hi steps exists, none of fewer than lo
    while lo < hi:
        mid = (lo + hi) // 2
        probe = safe_plan(problem, x0, mid, "goal", goal, time_limit_s)
        if probe.feasible:
            hi, best = mid, probe
        else:
            lo = mid + 1
    return hi, best


def time_optimal_route(
    problem: LinearSafetyProblem, x0: np.ndarray, goal: np.ndarray, steps: int
) -> np.ndarray | None:
    """States ``(steps+1, n)`` of an exact route at the goal from the earliest step ``K*`` on
    (:func:`earliest_arrival`), the cheapest such (sum of 1-norm errors, 1 % gap, time-limited;
    else the bisection's plan), held at the goal afterwards; ``None`` if the goal is not reachable
    within ``steps``."""
    found = earliest_arrival(problem, x0, goal, steps)
    if found is None:
        return None
    k_star, route = found
    cheap = safe_plan(problem, x0, k_star, "goal", goal, REFERENCE_TIME_LIMIT_S, 1, 1.0)
    xs = cheap.x if cheap.feasible else route.x
    return np.vstack([xs, np.tile(np.asarray(goal, float), (steps - k_star, 1))])


def reference(
    problem: LinearSafetyProblem, x0: np.ndarray, goal: np.ndarray, steps: int
) -> np.ndarray | None:
    """States ``(steps+1, n)`` of a safe route from ``x0``: ending at the goal if it can,
    else closest to it (its final error counted ``REST_STEPS`` more times); ``None`` if no plan.

    First the relaxed plan (``S`` kept off every ``REFERENCE_EVERY`` steps, time-limited); if it
    ends at the goal and :func:`exactly_safe` holds, it is also the optimum of the exact problem
    and is used. Else it may cut through ``S`` between its checkpoints, where the MPC cannot
    follow (it lags, or stops at the band's edge), or it timed out (under load): then the exact
    :func:`time_optimal_route` is used when the goal is reachable. The route only shapes the
    MPC's cost; the MPC's own constraints keep the closed loop safe.
    """
    relaxed = safe_plan(
        problem, x0, steps, "goal", goal, REFERENCE_TIME_LIMIT_S, REFERENCE_EVERY, 1.0
    )
    if relaxed.feasible and exactly_safe(problem, relaxed.x):
        return relaxed.x
    exact = time_optimal_route(problem, x0, goal, steps)
    if exact is not None:
        return exact
    if relaxed.feasible:
        return relaxed.x
    closest = safe_plan(
        problem, x0, steps, "free", goal, REFERENCE_TIME_LIMIT_S, REFERENCE_EVERY, 1.0 + REST_STEPS
    )
    return closest.x if closest.feasible else None


def guided_simulate(
    problem: LinearSafetyProblem,
    mpc: CollisionFreeMpc,
    x0: np.ndarray,
    goal: np.ndarray,
    steps: int,
) -> MpcResult:
    """The closed loop of :func:`.mpc.simulate`; a problem that :func:`needs_reference` follows
    :func:`reference` and re-plans a :func:`time_optimal_route` from the state (``steps`` steps at
    most) when it falls off its route."""
    if not needs_reference(problem):
        return simulate(mpc, x0, goal, steps)
    ref = reference(problem, x0, goal, steps)
    replan = lambda x: time_optimal_route(problem, x, goal, steps)  # noqa: E731
    return simulate(mpc, x0, goal, steps, reference=ref, replan=replan)
