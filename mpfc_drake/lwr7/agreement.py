"""SNOPT against the real-time iteration on states sampled from a seven-joint run.

At a logged sample k of an rti run: the state the NMPC solved from, x_0 = (q_k, q'_k,
theta_k, theta'_k [, gamma_k, gamma'_k]) (the log's q, v and the block's reference, which
holds x_0's virtual states), the force it measured (f_contact at t_k) held over the horizon
(Remark 5.1), and p = ocp.parameters(q_k, theta_k, f). On that one OCP (4.41):

- ``rti``: the Gauss-Newton real-time iteration iterated to convergence from a cold start
  (RtiSolver.solve(cold=True));
- ``snopt``: SNOPT on the plain transcription, converged tightly (solvers/nlp.py's
  reference_solver: optimality 1e-9, feasibility 1e-10), started from the converged RTI's
  plan (``warm``: a better point nearby would move it) or from the zero-input rollout
  (``cold``: slow on the seven joints; 75 s a solve measured at load 6 on 2 cores);
- ``closed_loop``: the u_k the closed loop applied (one warm-started RTI step a sample).

They agree when the first inputs u_0 and the costs match (the figures :func:`compare_at`
returns).
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.config import Scenario
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.solvers.nlp import reference_solver
from mpfc_drake.solvers.rti import RtiSolver


def initial_state(log: dict, k: int, nx: int) -> np.ndarray:
    """x_0 of the solve at row k (module docstring)."""
    virtual = [log[key][k] for key in ("theta", "theta_dot", "gamma", "gamma_dot")]
    return np.concatenate([log["q"][k], log["v"][k], virtual[: nx - 2 * log["q"].shape[1]]])


def compare_at(scenario: Scenario, log: dict, rows, start: str = "warm") -> list[dict]:
    """One dict a row: the row, t [s], max |u_0| differences [N m] (rti - snopt,
    closed loop - snopt), the costs of rti and snopt and their relative difference, each
    solver's status; SNOPT started ``warm`` or ``cold`` (module docstring)."""
    ocp = PathFollowingOcp.from_scenario(scenario)
    u = ocp.layout.u
    rti, snopt = RtiSolver(ocp), reference_solver(ocp)
    out = []
    for k in rows:
        x0 = initial_state(log, k, ocp.nx)
        p = ocp.parameters(x0[ocp.layout.q], x0[ocp.layout.theta], log["f_contact"][k])
        W = np.zeros((ocp.N, ocp.nu))
        X = ocp.rollout(x0, W, p)
        a = rti.solve(x0, p, X, W, cold=True)
        b = snopt.solve(x0, p, *((a.X, a.W) if start == "warm" else (X, W)), cold=True)
        cost_a = ocp.cost(ocp.rollout(x0, a.W, p), a.W, p)
        cost_b = ocp.cost(ocp.rollout(x0, b.W, p), b.W, p)
        out.append({
            "row": int(k), "t_s": float(log["t"][k]), "rti_ok": bool(a.ok),
            "snopt_ok": bool(b.ok), "snopt_status": b.status,
            "snopt_iterations": int(b.iterations),
            "du0_rti_snopt_N_m": float(np.max(np.abs(a.W[0, u] - b.W[0, u]))),
            "du0_closed_loop_snopt_N_m": float(np.max(np.abs(log["u"][k] - b.W[0, u]))),
            "max_abs_u0_N_m": float(np.max(np.abs(b.W[0, u]))),
            "cost_rti": float(cost_a), "cost_snopt": float(cost_b),
            "cost_relative_difference": float((cost_a - cost_b) / abs(cost_b)),
        })
    return out
