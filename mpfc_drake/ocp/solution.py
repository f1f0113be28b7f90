"""What every OCP solver returns and the interface the NMPC block calls (SNOPT, IPOPT, RTI).

Shared by solvers/nlp.py, solvers/rti.py, the NMPC block and metrics.py, so that none of them
imports another solver's module for a type.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

#: How a sample's QP was solved (the ``qp_path`` diagnostic of the real-time iteration), and
#: the keys of its ``stats``; -1 in the log for solvers without a QP of their own.
QP_PATHS = ("unconstrained", "warm_active_set", "library", "failed")


@dataclass
class OcpSolution:
    """A solver's answer: trajectories X (N+1, nx), W (N, nu) and its statistics."""

    X: np.ndarray
    W: np.ndarray
    ok: bool
    cost: float
    iterations: int
    status: str


@runtime_checkable
class Solver(Protocol):
    """An OCP solver as the NMPC block uses it. ``p`` is the per-solve parameter vector of
    PathFollowingOcp.parameters (held contact torque, exerted force, admittance reference):
    passed to every call, never stored in the problem."""

    name: str
    #: Feedback-phase time of the last solve [s] (measurement to u), None: the whole solve.
    last_feedback_s: float | None
    #: Index into QP_PATHS of the last solve's QP, -1 for none.
    last_qp_path: int
    #: Counts of the QP paths taken (empty for solvers without a QP of their own).
    stats: dict[str, int]

    def solve(self, x0: np.ndarray, p: np.ndarray, X_guess: np.ndarray, W_guess: np.ndarray,
              cold: bool = False) -> OcpSolution:
        """Solve from the measured x0 with parameters p, warm-started at (X_guess, W_guess)
        (cold: no previous plan, a larger iteration budget)."""
        ...

    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The warm start for the next sample: drop the first node, predict one more with the
        last input repeated."""
        ...
