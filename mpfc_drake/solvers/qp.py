"""The RTI's condensed QP by DAQP (a dual active-set method), hot-started as qpOASES is.

min 1/2 dW^T H dW + b^T dW  s.t.  lo <= [I; G] dW <= hi: the input bounds (4.41g) are
DAQP's simple bounds, the state rows G (4.41f) its general constraints. H and G are known
after the preparation, so their factorization (DAQP's update of H and A) is done there;
the feedback phase only passes b and the bounds and solves, starting from the previous
sample's active set shifted by one node. An active-set method ends on a vertex of the
KKT conditions: the exact optimum of the convex QP (primal tolerance ``PRIMAL_TOL``).
"""

from __future__ import annotations

import daqp
import numpy as np

from mpfc_drake.solvers import daqp_c

PRIMAL_TOL = 1e-9  # constraint violation accepted [rad, rad/s, N m]
ACTIVE, LOWER = 1, 2  # DAQP's sense bits: a constraint in the working set, at its lower bound


class DaqpQp:
    """One DAQP workspace for the QPs of a horizon: ``set_matrices`` (preparation), then
    ``solve`` (feedback). ``lam``: the multipliers of the last solve (> 0 upper bound)."""

    def __init__(self, n: int, m_state: int, nu: int, nx: int,
                 buffers: dict[str, np.ndarray] | None = None):
        """``buffers``: arrays for DAQP's f, blower, bupper and x (daqp_c.CWorkspace)."""
        self.n, self.m = n, n + m_state
        self.nu, self.nx = nu, nx
        # DAQP's C API on fixed buffers (solvers/daqp_c.py), else its Python wrapper.
        self._c = (daqp_c.CWorkspace(n, self.m, PRIMAL_TOL, buffers) if daqp_c.available()
                   else None)
        self._model = None if self._c is not None else daqp.Model()
        self._ready = False
        self.lam = np.zeros(self.m)  # one buffer (solvers/preparation.py's C code reads it)
        self.sense = np.zeros(self.m, dtype=np.int32)
        self.iterations = 0
        # Row k of the shifted active set is row _shift[k] of the last one.
        w = np.arange(n).reshape(-1, nu)
        x = np.arange(n, self.m).reshape(-1, nx)
        self._shift = np.concatenate([w[1:].ravel(), w[-1], x[1:].ravel(), x[-1]])
        self.shift_rows = self._shift.astype(np.intc)  # for C code
        self._keep = np.ones(self.m, dtype=np.int32)

    def set_matrices(self, H: np.ndarray, G: np.ndarray) -> None:
        if self._c is not None:
            self._c.set_matrices(H, G)
            return
        if not self._ready:
            ones = np.ones(self.m)
            self._model.setup(H, np.zeros(self.n), G, ones, -ones, self.sense)
            self._model.settings = {"primal_tol": PRIMAL_TOL}
            self._ready = True
        else:
            self._model.update(H=H, A=G)

    def warm_sense(self, coupled: np.ndarray) -> np.ndarray:
        """DAQP's sense of the last solution's active set shifted by one node (node k+1's
        rows become node k's, the last node repeats), on the rows that depend on dW. (The
        compiled preparation, solvers/preparation.py, computes the same in C: keep the two
        alike; tests/test_rti.py checks that their closed loops are equal to the bit.)"""
        keep = self._keep
        keep[self.n:] = coupled
        lam = self.lam[self._shift]
        return ((ACTIVE * (lam != 0.0) + LOWER * (lam < 0.0)) * keep).astype(np.int32)

    def solve(self, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, sense: np.ndarray):
        """(dW, exit flag): flag 1 optimal; dW None if DAQP failed."""
        if self._c is not None:
            flag, self.iterations = self._c.solve(b, lo, hi, sense)
            if flag != 1:
                return None, flag
            self.lam[...] = self._c.lam
            return self._c.x.copy(), flag
        self._model.update(f=b, bupper=hi, blower=lo, sense=sense)
        x, _, flag, info = self._model.solve()
        self.iterations = int(info["iterations"])
        if flag != 1:
            return None, flag
        self.lam[...] = info["lam"]
        return np.asarray(x, dtype=float), flag

    @property
    def c_workspace(self) -> daqp_c.CWorkspace | None:
        """The C workspace (None: the Python wrapper is used)."""
        return self._c

    def stage_sense(self, sense: np.ndarray) -> None:
        """The working set the next solve by C code (c_workspace.c_handles) starts from."""
        self._c.sense[...] = sense

    def record_c_solve(self) -> int:
        """After a solve by C code: its exit flag; iterations and (on success) lam as solve
        records them."""
        flag, self.iterations = self._c.solved_by_c()
        if flag == 1:
            self.lam[...] = self._c.lam
        return flag

    def forget(self) -> None:
        """No warm start for the next solve (after a failure or a cold start)."""
        self.lam[...] = 0.0

