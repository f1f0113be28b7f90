"""DAQP's C API through ctypes, on the symbols of the installed ``daqp`` extension.

The Python wrapper (``daqp.Model``) spends most of a small QP's solve in Python: each
``update`` re-wraps its arrays and each ``solve`` copies its results into new arrays and a
dict. Here the problem's pointers are set once to fixed buffers and a feedback phase is two
C calls, ``daqp_update_ldp`` and ``daqp_solve``, exactly the calls the wrapper makes (the
same masks, so the same iterates). The structs mirror DAQP 0.11.0's ``types.h`` and
``api.h``; for any other version of the package (or without the symbols) ``available()`` is
False and solvers/qp.py keeps the wrapper.
"""

from __future__ import annotations

import ctypes
from importlib import metadata

import numpy as np

from mpfc_drake.solvers.daqp_factor import SETTINGS_FIELDS, WORK_FIELDS, Factorizer

#: The daqp release whose struct layouts are mirrored below.
DAQP_VERSION = "0.11.0"
UPDATE_RINV, UPDATE_M, UPDATE_V, UPDATE_D, UPDATE_SENSE = 1, 2, 4, 8, 16  # constants.h

_dbl, _int = ctypes.c_double, ctypes.c_int
_pd, _pi, _pv = ctypes.POINTER(_dbl), ctypes.POINTER(_int), ctypes.c_void_p


class Problem(ctypes.Structure):
    """DAQPProblem: min 1/2 x'Hx + f'x s.t. blower <= [I; A] x <= bupper."""

    _fields_ = [("n", _int), ("m", _int), ("ms", _int), ("H", _pv), ("f", _pv), ("A", _pv),
                ("bupper", _pv), ("blower", _pv), ("sense", _pv), ("break_points", _pv),
                ("nh", _int), ("problem_type", _int)]


class Settings(ctypes.Structure):
    """DAQPSettings."""

    _fields_ = [("primal_tol", _dbl), ("dual_tol", _dbl), ("zero_tol", _dbl),
                ("pivot_tol", _dbl), ("progress_tol", _dbl), ("cycle_tol", _int),
                ("iter_limit", _int), ("fval_bound", _dbl), ("eps_prox", _dbl),
                ("eta_prox", _dbl), ("rho_soft", _dbl), ("rel_subopt", _dbl),
                ("abs_subopt", _dbl), ("sing_tol", _dbl), ("refactor_tol", _dbl),
                ("time_limit", _dbl), ("w_soft", _dbl), ("eq_reduction", _int),
                ("presolve", _int)]


class Workspace(ctypes.Structure):
    """DAQPWorkspace (only pointers, ints and doubles: no struct held by value)."""

    _fields_ = [("qp", _pv), ("n", _int), ("m", _int), ("ms", _int), ("M", _pd),
                ("dupper", _pd), ("dlower", _pd), ("Rinv", _pd), ("v", _pd), ("sense", _pi),
                ("scaling", _pd), ("RinvD", _pd), ("x", _pd), ("xold", _pd), ("lam", _pd),
                ("lam_star", _pd), ("u", _pd), ("fval", _dbl), ("L", _pd), ("D", _pd),
                ("xldl", _pd), ("zldl", _pd), ("reuse_ind", _int), ("WS", _pi),
                ("n_active", _int), ("iterations", _int), ("sing_ind", _int),
                ("prox_mask", _pi), ("n_prox", _int), ("soft_slack", _dbl),
                ("settings", ctypes.POINTER(Settings)), ("bnb", _pv), ("outer_iter", _int),
                ("hierarchy", _pv), ("avi", _pv), ("eq", _pv), ("timer", _pv), ("Mu", _pd),
                ("rho_ls", _pd), ("rho_us", _pd), ("w_ls", _pd), ("w_us", _pd),
                ("state", _int)]


class Result(ctypes.Structure):
    """DAQPResult."""

    _fields_ = [("x", _pv), ("lam", _pv), ("fval", _dbl), ("soft_slack", _dbl),
                ("exitflag", _int), ("iter", _int), ("nodes", _int), ("solve_time", _dbl),
                ("setup_time", _dbl)]


_LIB: ctypes.CDLL | None | bool = False  # False: not looked up yet


def _library() -> ctypes.CDLL | None:
    """The daqp extension as a C library, if it is DAQP_VERSION and has the symbols."""
    global _LIB
    if _LIB is False:
        _LIB = None
        try:
            import daqp

            if metadata.version("daqp") == DAQP_VERSION:
                lib = ctypes.CDLL(daqp.__file__)
                for name in ("allocate_daqp_settings", "setup_daqp_main", "daqp_update_ldp",
                             "daqp_solve", "free_daqp_workspace", "free_daqp_ldp"):
                    getattr(lib, name)
                lib.setup_daqp_main.argtypes = [ctypes.POINTER(Problem),
                                                ctypes.POINTER(Workspace), _pd, _int]
                _LIB = lib
        except (ImportError, OSError, AttributeError, metadata.PackageNotFoundError):
            _LIB = None
    return _LIB


def field_offsets() -> tuple[int, ...]:
    """The byte offsets of daqp_factor.WORK_FIELDS in DAQPWorkspace, then of
    SETTINGS_FIELDS in DAQPSettings (the ``offs`` of mpfc_daqp_factor)."""
    return (tuple(getattr(Workspace, f).offset for f in WORK_FIELDS)
            + tuple(getattr(Settings, f).offset for f in SETTINGS_FIELDS))


def available() -> bool:
    """True when the installed daqp is the mirrored release with its C symbols."""
    return _library() is not None


class CWorkspace:
    """One DAQP workspace on fixed buffers: ``setup(H, A)`` once, ``update_matrices`` after
    each preparation, ``solve(f, lo, hi, sense)`` per feedback. ``x`` and ``lam`` are the
    result buffers (overwritten by every solve)."""

    def __init__(self, n: int, m: int, primal_tol: float,
                 buffers: dict[str, np.ndarray] | None = None):
        """``buffers``: the f, blower, bupper and x arrays to use (e.g. the condenser's, so
        that its C code and DAQP share them); by default its own."""
        lib = _library()
        if lib is None:
            raise RuntimeError(f"daqp {DAQP_VERSION} with its C symbols is not installed")
        self._lib, self.n, self.m = lib, n, m
        self._libc = ctypes.CDLL(None)
        self._libc.calloc.restype = _pv
        self._libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        self._libc.free.argtypes = [_pv]
        self._work_ptr = self._libc.calloc(1, ctypes.sizeof(Workspace))
        self.work = Workspace.from_address(self._work_ptr)
        lib.allocate_daqp_settings(ctypes.c_void_p(self._work_ptr))
        self._primal_tol = primal_tol
        self.H, self.A = np.zeros((n, n)), np.zeros((m - n, n))  # C order, as DAQP reads
        own = {"f": np.zeros(n), "bupper": np.ones(m), "blower": -np.ones(m), "x": np.zeros(n)}
        own |= buffers or {}
        for name, a in own.items():
            size = n if name in ("f", "x") else m
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape != (size,):
                raise ValueError(f"CWorkspace: buffer {name} must be float64 of shape ({size},)")
        self.f, self.x = own["f"], own["x"]
        self.bupper, self.blower = own["bupper"], own["blower"]
        self.bupper[...], self.blower[...] = 1.0, -1.0  # the setup's bounds, as the wrapper's
        self.sense = np.zeros(m, dtype=np.intc)
        self.lam = np.zeros(m)
        self.qp = Problem(n, m, n, *(a.ctypes.data for a in (
            self.H, self.f, self.A, self.bupper, self.blower, self.sense)), None, 0, 0)
        self.result = Result(self.x.ctypes.data, self.lam.ctypes.data)
        self._set = self._solved = False
        self._args_update = (ctypes.c_void_p(self._work_ptr), ctypes.byref(self.qp))
        self._args_solve = (ctypes.byref(self.result), ctypes.c_void_p(self._work_ptr))
        self._own_sense = self.qp.sense
        self.factorizer: Factorizer | None = None  # built by the setup

    def set_matrices(self, H: np.ndarray, A: np.ndarray) -> None:
        """H (n, n) and A (m - n, n) copied into the workspace's buffers; the first call sets
        DAQP up, later ones update its factorization (the wrapper's setup / update(H, A))."""
        np.copyto(self.H, H)
        np.copyto(self.A, A)
        lib, work = self._lib, self._args_update[0]
        if not self._set:
            setup_time = _dbl(0.0)
            flag = lib.setup_daqp_main(ctypes.byref(self.qp), ctypes.cast(
                work, ctypes.POINTER(Workspace)), ctypes.byref(setup_time), 0)
            if flag < 0:
                raise RuntimeError(f"DAQP setup failed (exit flag {flag})")
            self.work.settings.contents.primal_tol = self._primal_tol  # as the wrapper: after
            self._work_sense = ctypes.cast(self.work.sense, _pv).value  # allocated by setup
            self.factorizer = Factorizer(self._work_ptr, field_offsets(), self.H, self.A,
                                         self.blower, self.bupper)
            self._set = True
            return
        self.update_factorization()

    def update_factorization(self) -> None:
        """DAQP's update of its factorization after H and A changed: mpfc_daqp_factor (the
        same numbers, solvers/daqp_factor.py) where it applies, else DAQP's own update."""
        if self.factorizer.factor():
            return
        lib = self._lib
        # As daqp.Model.update(H=, A=): the constraint states of the last solve (DAQP's own),
        # before any solve the last ones given.
        if self._solved:
            self.qp.sense = self._work_sense
        lib.daqp_update_ldp(UPDATE_RINV | UPDATE_M | UPDATE_SENSE, *self._args_update)
        self.qp.sense = self._own_sense

    def solve(self, f: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              sense: np.ndarray) -> tuple[int, int]:
        """(exit flag, iterations) of the QP with gradient f, bounds lo <= [I; A] x <= hi and
        the starting working set ``sense`` (DAQP's bits); the answer is in x and lam."""
        for mine, given in ((self.f, f), (self.blower, lo), (self.bupper, hi)):
            if given is not mine:
                mine[...] = given
        self.sense[...] = sense
        lib = self._lib
        lib.daqp_update_ldp(UPDATE_V | UPDATE_D | UPDATE_SENSE, *self._args_update)
        lib.daqp_solve(*self._args_solve)
        self._solved = True
        return self.result.exitflag, self.result.iter

    @property
    def ready(self) -> bool:
        """Set up and solved once: set_matrices updates from DAQP's own working set."""
        return self._set and self._solved

    @property
    def work_sense(self) -> int:
        """The address of DAQP's own working set (allocated by the setup)."""
        return self._work_sense

    @property
    def sense_offset(self) -> int:
        """The offset of the problem's sense pointer in its struct (for C code that swaps
        it as set_matrices does)."""
        return Problem.sense.offset

    def c_handles(self) -> tuple[ctypes.c_void_p, ...]:
        """(daqp_update_ldp, daqp_solve, workspace, problem, result) as C pointers, for C
        code that runs the update and the solve itself (solvers/condensing.py)."""
        lib = self._lib
        return tuple(ctypes.c_void_p(v) for v in (
            ctypes.cast(lib.daqp_update_ldp, _pv).value, ctypes.cast(lib.daqp_solve, _pv).value,
            self._work_ptr, ctypes.addressof(self.qp), ctypes.addressof(self.result)))

    def solved_by_c(self) -> tuple[int, int]:
        """(exit flag, iterations) of a solve made by C code through c_handles."""
        self._solved = True
        return self.result.exitflag, self.result.iter

    def __del__(self):
        ptr = getattr(self, "_work_ptr", None)
        if ptr:
            work = ctypes.c_void_p(ptr)
            self._lib.free_daqp_workspace(work)
            self._lib.free_daqp_ldp(work)
            self._libc.free(work)
            self._work_ptr = None
