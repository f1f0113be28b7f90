"""The OCP's cost (5.4) as least-squares residuals, so that Gauss-Newton (RTI) and the NLP
solvers share it: J = period * (sum_{k=1}^{N} ||r_x(x_k, p)||^2 + sum_{k=0}^{N-1} ||r_w(w_k, p)||^2)
(4.41a).

r_x = (sqrt(w_1..m) e, sqrt(w_{m+1}) (theta - theta_f) [, sqrt(w_f) (F_d - f^)]
[, sqrt(w_v) q'] [, sqrt(w_p) (q - q_posture)]) with e = h(q) - p~(theta, gamma) (m,) (4.41e)
(the planar thesis: m = 2, (e1, e2)), and r_w = sqrt(R) (w - w_ref(p)). The parameters p are
an argument of every evaluation (ocp/model.py and ocp/layout.py for their layout).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.ocp.codegen import load_vectorized_library
from mpfc_drake.ocp.layout import OcpLayout
from mpfc_drake.ocp.model import OcpModel

# The rows (e (m), theta - theta_f [, joint velocity (n), posture (n)]) of r_x and dr_x/dx
# at K nodes from the path terms T = (p, dp/dtheta, d, dd/dtheta) (4, K, m): the numpy
# formulas of node_residuals, the same operations in the same order (row-major arrays; Jr's
# other rows are zeroed). n joints, theta at x[ith], gamma at x[ig].
NODE_RESIDUALS_C = r"""
#include <string.h>
void mpfc_node_residuals(int K, int nx, int nres, int adm, int n, int m, int ith, int ig,
                         int off_v, int nv, int off_p, int npos,
                         const double *X, const double *y, const double *Jy, const double *T,
                         const double *sw, const double *sv, const double *sp,
                         const double *qp, double theta_f, double *r, double *Jr)
{
    memset(Jr, 0, sizeof(double) * K * nres * nx);
    for (int k = 0; k < K; ++k) {
        const double *x = X + k * nx;
        const double g = adm ? x[ig] : 0.0;
        double *rk = r + k * nres, *Jk = Jr + k * nres * nx;
        for (int i = 0; i < m; ++i) {
            const double p = T[k * m + i], dp = T[m * K + k * m + i];
            double target = p, de;
            if (adm) {
                const double d = T[2 * m * K + k * m + i], dd = T[3 * m * K + k * m + i];
                target = p + d * g;                     /* (4.39) */
                de = -(dp + dd * g);
                Jk[i * nx + ig] = -sw[i] * d;
            } else {
                de = -dp;
            }
            rk[i] = sw[i] * (y[k * m + i] - target);    /* (4.41e) */
            for (int j = 0; j < n; ++j)
                Jk[i * nx + j] = sw[i] * Jy[k * m * n + i * n + j];
            Jk[i * nx + ith] = sw[i] * de;
        }
        rk[m] = sw[m] * (x[ith] - theta_f);               /* (5.4) */
        Jk[m * nx + ith] = sw[m];
        for (int j = 0; j < nv; ++j) {                  /* redundancy: sqrt(w_v) q' */
            rk[off_v + j] = sv[j] * x[n + j];
            Jk[(off_v + j) * nx + n + j] = sv[j];
        }
        for (int j = 0; j < npos; ++j) {                /* sqrt(w_p) (q - q_posture) */
            rk[off_p + j] = sp[j] * (x[j] - qp[j]);
            Jk[(off_p + j) * nx + j] = sp[j];
        }
    }
}
"""


class _CompiledNodeResiduals:
    """node_residuals' rows but the force row for the horizon's K nodes in one C call on
    fixed buffers (ocp/codegen.py's load_vectorized_library); ``ok`` False without a C
    compiler."""

    def __init__(self, K: int, layout: OcpLayout, nres: int, sqrt_w: np.ndarray,
                 theta_final: float, redundancy: _Redundancy):
        lib = load_vectorized_library("mpfc_node_residuals", NODE_RESIDUALS_C)
        self.ok = lib is not None
        if not self.ok:
            return
        L = layout
        n, m, nx = L.n, L.m, L.nx
        self.K = K
        self.X, self.y, self.Jy = np.zeros((K, nx)), np.zeros((K, m)), np.zeros((K, m, n))
        self.T = np.zeros((4, K, m))
        self.r, self.Jr = np.zeros((K, nres)), np.zeros((K, nres, nx))
        self._sw = np.array(sqrt_w, dtype=float)
        red = redundancy
        self._sv, self._sp, self._qp = (np.zeros(n) if a is None else np.array(a, dtype=float)
                                        for a in (red.sqrt_velocity, red.sqrt_posture,
                                                  red.posture))
        ptr = [ctypes.c_void_p(a.ctypes.data)
               for a in (self.X, self.y, self.Jy, self.T, self._sw, self._sv, self._sp,
                         self._qp)]
        out = [ctypes.c_void_p(a.ctypes.data) for a in (self.r, self.Jr)]
        ints = (K, nx, nres, int(L.admittance), n, m, L.theta,
                L.gamma if L.admittance else 0, red.velocity_row, red.n_velocity,
                red.posture_row, red.n_posture)
        self._call = (lib.mpfc_node_residuals,
                      (*(ctypes.c_int(i) for i in ints), *ptr, ctypes.c_double(theta_final),
                       *out))

    def c_buffers(self) -> dict[str, np.ndarray]:
        """The fixed arrays mpfc_node_residuals reads besides the nodes and outputs: the
        path terms T (4, K, m) and the weights (sqrt w, sqrt w_v, sqrt w_p, q_posture)."""
        return {"T": self.T, "sw": self._sw, "sv": self._sv, "sp": self._sp, "qp": self._qp}

    def __call__(self, Xk, y, Jy, terms):
        """r, Jr (new arrays) from the nodes, h(q), dh/dq and the path terms."""
        self.X[...], self.y[...], self.Jy[...] = Xk, y, Jy
        T = self.T
        for i, term in enumerate(terms):
            T[i] = term
        f, args = self._call
        f(*args)
        return self.r.copy(), self.Jr.copy()


@dataclass(frozen=True)
class _Redundancy:
    """The redundancy rows of r_x (OcpCost's docstring): sqrt(w_v) q' from ``velocity_row``
    and sqrt(w_p) (q - q_posture) from ``posture_row`` (None: no rows)."""

    sqrt_velocity: np.ndarray | None
    sqrt_posture: np.ndarray | None
    posture: np.ndarray | None
    velocity_row: int
    posture_row: int

    @property
    def n_velocity(self) -> int:
        return 0 if self.sqrt_velocity is None else len(self.sqrt_velocity)

    @property
    def n_posture(self) -> int:
        return 0 if self.sqrt_posture is None else len(self.sqrt_posture)


class OcpCost:
    """Residuals of (5.4) [and (3.31)] at the nodes, with their exact Jacobians.

    Rows of r_x: e = h(q) - p~ (m), theta - theta_f, [the force error (3.31)],
    [sqrt(w_v) q' (n)], [sqrt(w_p) (q - q_posture) (n)]. The last two resolve the
    redundancy of an arm with more joints than tool coordinates (the seven-joint LWR IV has
    four for a 3-D point): without them the null-space motion of J = dh/dq is undetermined
    by the cost (only the torque cost R, at second order through the dynamics, sees it), the
    Gauss-Newton Hessian J_r^T J_r is singular in those directions, and the joints drift
    along the self-motion manifold into their limits. A small weight on q' damps the
    self-motion; one on q - q_posture (lwr7/robot.py's POSTURE_RAD, the posture the inverse
    kinematics starts from) holds it. Settings ``weights_joint_velocity`` w_v (n) [cost
    per (rad/s)^2, like weights_w per m^2], ``weights_posture`` w_p (n) [cost per rad^2],
    ``posture`` (n) [rad]; empty: no rows (the planar problem of the thesis, unchanged).
    """

    def __init__(self, settings, direction: ForceDirection, model: OcpModel):
        self.s = settings
        self.direction = direction
        self.path = direction.path
        self.model = model
        self.layout = L = model.layout
        self.with_admittance = model.admittance is not None
        self._sqrt_w = np.sqrt(np.asarray(settings.weights_w, dtype=float))
        self._sqrt_r = np.sqrt(np.asarray(settings.weights_r, dtype=float))
        if len(self._sqrt_w) != L.m + 1 or len(self._sqrt_r) != L.nu:
            raise ValueError(f"weights_w: needs {L.m + 1} entries (the tool's {L.m} "
                             f"coordinates and theta), weights_r {L.nu} (u and v); got "
                             f"{len(self._sqrt_w)} and {len(self._sqrt_r)}")
        self.n_res_state = L.m + 1  # (e (m), theta - theta_f)
        n_param = model.n_param
        # Input reference w_ref = S_ref p of the input cost (input_residual).
        self.input_reference_jacobian = np.zeros((model.nu, n_param))
        if settings.input_reference == "held_force":
            self.input_reference_jacobian[L.u, L.tau] = -np.eye(L.n)  # u_ref = -tau_ext
        elif settings.input_reference != "zero":
            raise ValueError(f"input_reference: {settings.input_reference!r} is not "
                             "held_force | zero")
        # Predictive impedance (3.31): one more residual row a node, the force error.
        self.force_residual = settings.force_weight > 0.0
        self.force_row = L.m + 1
        if self.force_residual:
            if self.with_admittance:
                raise ValueError("the force-error residual (3.31) replaces the admittance")
            self.n_res_state += 1  # (e, theta - theta_f, F_d - f^)
            self._sqrt_wf = float(np.sqrt(settings.force_weight))
        self.redundancy = self._redundancy_rows(settings, L)
        self.n_res_state += self.redundancy.n_velocity + self.redundancy.n_posture
        #: d r_x / d p of every node (the force row depends on the measured f and depth).
        self.residual_parameter_jacobian = np.zeros((self.n_res_state, n_param))
        if self.force_residual:
            self.residual_parameter_jacobian[self.force_row, L.force] = -self._sqrt_wf
            self.residual_parameter_jacobian[self.force_row, L.depth] = (
                self._sqrt_wf * settings.assumed_stiffness)  # d r_f / d delta_0
        compiled = _CompiledNodeResiduals(settings.horizon_steps, L, self.n_res_state,
                                          self._sqrt_w, settings.theta_final,
                                          self.redundancy)
        self._compiled = compiled if compiled.ok else None

    @property
    def compiled_residuals(self) -> _CompiledNodeResiduals | None:
        """The horizon's node residuals in C (None without a C compiler)."""
        return self._compiled

    def _redundancy_rows(self, s, L) -> _Redundancy:
        """The redundancy rows' weights (class docstring), checked against n."""
        wv = tuple(getattr(s, "weights_joint_velocity", ()))
        wp = tuple(getattr(s, "weights_posture", ()))
        posture = tuple(getattr(s, "posture", ()))
        for key, value in (("weights_joint_velocity", wv), ("weights_posture", wp)):
            if value and (len(value) != L.n or min(value) < 0.0):
                raise ValueError(f"{key}: needs {L.n} weights >= 0 (one a joint) or none, "
                                 f"got {list(value)}")
        if wp and len(posture) != L.n:
            raise ValueError(f"posture: needs {L.n} joint positions [rad] with "
                             f"weights_posture, got {list(posture)}")
        row = self.n_res_state
        n_v = len(wv)
        return _Redundancy(np.sqrt(wv) if wv else None, np.sqrt(wp) if wp else None,
                           np.array(posture, dtype=float) if wp else None, row, row + n_v)

    # -- state residuals --------------------------------------------------------------------
    def node_residuals(self, Xk: np.ndarray, y: np.ndarray, Jy: np.ndarray, p: np.ndarray):
        """r_x (K, n_res_state) and dr_x/dx (K, n_res_state, nx) at the nodes Xk (K, nx),
        from the outputs y = h(q) (K, m) and dh/dq (K, m, n) given. The horizon's N nodes
        (the RTI's linearization) in one compiled call, when a C compiler is there."""
        compiled = self._compiled
        if compiled is not None and len(Xk) == compiled.K:
            theta = Xk[:, self.layout.theta]
            r, Jr = compiled(Xk, y, Jy, self.path_terms(theta))
            if self.force_residual:
                self._force_rows(theta, y, Jy, r, Jr, p)
            return r, Jr
        return self._node_residuals_numpy(Xk, y, Jy, p)

    def path_terms(self, theta):
        """What the compiled residuals read at the nodes' theta: (p, p', d, d') with the
        admittance (4.39), else (p, p') (the path itself is followed, (2.26))."""
        if self.with_admittance:
            return self.direction.path_terms(theta)
        return self.path.position(theta), self.path.first(theta)

    def _node_residuals_numpy(self, Xk, y, Jy, p):
        """node_residuals in numpy (any K; the compiled call's reference)."""
        L = self.layout
        m, ith = L.m, L.theta
        theta = Xk[:, ith]
        sw = self._sqrt_w
        swe = sw[0:m]
        K = len(Xk)
        r = np.empty((K, self.n_res_state))
        Jr = np.zeros((K, self.n_res_state, self.model.nx))
        # the path terms of all K nodes at once (paths.py's vectorized / closed forms),
        # the products written into r and Jr in place
        if not self.with_admittance:
            target, de_dtheta = self.path.position(theta), -self.path.first(theta)
        else:
            gamma = Xk[:, L.gamma, None]
            pp, dp, d, dd = self.direction.path_terms(theta)
            target = pp + d * gamma  # (4.39)
            de_dtheta = -(dp + dd * gamma)
            np.multiply(-swe, d, out=Jr[:, 0:m, L.gamma])
        np.multiply(swe, y - target, out=r[:, 0:m])  # (4.41e)
        np.multiply(sw[m], theta - self.s.theta_final, out=r[:, m])  # (5.4)
        np.multiply(sw[0:m, None], Jy, out=Jr[:, 0:m, L.q])
        np.multiply(swe, de_dtheta, out=Jr[:, 0:m, ith])
        Jr[:, m, ith] = sw[m]
        red = self.redundancy
        if red.n_velocity:  # sqrt(w_v) q'
            rows = slice(red.velocity_row, red.velocity_row + L.n)
            r[:, rows] = red.sqrt_velocity * Xk[:, L.v]
            Jr[:, rows, L.v] = np.diag(red.sqrt_velocity)
        if red.n_posture:  # sqrt(w_p) (q - q_posture)
            rows = slice(red.posture_row, red.posture_row + L.n)
            r[:, rows] = red.sqrt_posture * (Xk[:, L.q] - red.posture)
            Jr[:, rows, L.q] = np.diag(red.sqrt_posture)
        if self.force_residual:
            self._force_rows(theta, y, Jy, r, Jr, p)
        return r, Jr

    def _force_rows(self, theta, y, Jy, r, Jr, p) -> None:
        """Predictive impedance (3.31): r_f = sqrt(w_f) (F_d - f^_k), the force predicted by
        the spring model from the measured one, f^_k = f + k^_e (delta_k - delta_0), with
        delta = d(theta)^T (h(q) - p(theta)) the depth along d (delta_0 at the measurement).
        With the path-error rows, the steady state trades force against position as (3.25):
        f = F_d w_f k^_e k_e / (w_1 + w_f k^_e k_e) on a spring k_e whose surface is the path."""
        s, sf, L, row = self.s, self._sqrt_wf, self.layout, self.force_row
        pp, dp, d, dd = self.direction.path_terms(theta)
        off = y - pp
        depth = np.sum(d * off, axis=1)
        k = s.assumed_stiffness
        r[:, row] = sf * (s.desired_force - p[L.force] - k * (depth - p[L.depth]))
        Jr[:, row, L.q] = -sf * k * np.einsum("ki,kij->kj", d, Jy)
        Jr[:, row, L.theta] = -sf * k * (np.sum(dd * off, axis=1) - np.sum(d * dp, axis=1))

    def state_residual(self, x: np.ndarray, p: np.ndarray, jacobian: bool = True):
        """r_x and dr_x/dx at one node."""
        y, Jy = self.model.output(x[self.layout.q])
        r, Jr = self.node_residuals(x[None], y[None], Jy[None], p)
        return (r[0], Jr[0]) if jacobian else r[0]

    def path_error(self, x: np.ndarray) -> np.ndarray:
        """e = h(q) - p~(theta, gamma) (4.41e); gamma = 0 without admittance (2.26)."""
        L = self.layout
        gamma = x[L.gamma] if self.with_admittance else 0.0
        return self.model.output(x[L.q])[0] - self.direction.updated_path(x[L.theta], gamma)

    # -- input residuals --------------------------------------------------------------------
    def input_reference(self, p: np.ndarray) -> np.ndarray:
        """w_ref = (u_ref, 0) of the input cost. ``held_force``: u_ref = -J(q_0)^T f, the
        torque that holds the measured force (Remark 5.1). Measured from u = 0 (``zero``, the
        literal (5.4)), the held torque's share of R makes every path acceleration whose
        torque adds to it cost at first order, while the timing-law term gains only at second
        order over the short horizon: on circle_force the tool brakes to rest at
        theta = -5.46 and stays there."""
        return self.input_reference_jacobian @ p

    def input_residual(self, w: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r_w = sqrt(R) (w - w_ref) (of one w, or of every row of W) and its (constant)
        Jacobian (5.4)."""
        return self._sqrt_r * (w - self.input_reference(p)), np.diag(self._sqrt_r)

    def __call__(self, X: np.ndarray, W: np.ndarray, p: np.ndarray) -> float:
        """J = period * (sum_{k=0}^{N} ||r_x(x_k)||^2 + sum_{k=0}^{N-1} ||r_w(w_k)||^2)."""
        total = sum(float(np.sum(self.state_residual(x, p, False) ** 2)) for x in X)
        total += float(np.sum(self.input_residual(W, p)[0] ** 2))
        return self.s.period_s * total
