"""The OCP's cost (5.4) as least-squares residuals, so that Gauss-Newton (RTI) and the NLP
solvers share it: J = period * (sum_{k=1}^{N} ||r_x(x_k, p)||^2 + sum_{k=0}^{N-1} ||r_w(w_k, p)||^2)
(4.41a).

r_x = (sqrt(w1) e1, sqrt(w2) e2, sqrt(w3) (theta - theta_f) [, sqrt(w_f) (F_d - f^)]) with
e = h(q) - p~(theta, gamma) (4.41e), and r_w = sqrt(R) (w - w_ref(p)). The parameters p are
an argument of every evaluation (ocp/model.py for their layout).
"""

from __future__ import annotations

import ctypes

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.ocp.codegen import load_c_library
from mpfc_drake.ocp.model import P_DEPTH, P_FORCE, P_TAU, OcpModel

# The rows (e1, e2, theta - theta_f) of r_x and dr_x/dx at K nodes from the path terms
# T = (p, dp/dtheta, d, dd/dtheta) (4, K, 2): the numpy formulas of node_residuals, the same
# operations in the same order (row-major arrays; Jr's other rows are zeroed).
_SOURCE = r"""
#include <string.h>
void mpfc_node_residuals(int K, int nx, int nres, int adm, const double *X, const double *y,
                         const double *Jy, const double *T, const double *sw,
                         double theta_f, double *r, double *Jr)
{
    memset(Jr, 0, sizeof(double) * K * nres * nx);
    for (int k = 0; k < K; ++k) {
        const double *x = X + k * nx;
        const double g = adm ? x[6] : 0.0;
        double *rk = r + k * nres, *Jk = Jr + k * nres * nx;
        for (int i = 0; i < 2; ++i) {
            const double p = T[k * 2 + i], dp = T[2 * K + k * 2 + i];
            double target = p, de;
            if (adm) {
                const double d = T[4 * K + k * 2 + i], dd = T[6 * K + k * 2 + i];
                target = p + d * g;                     /* (4.39) */
                de = -(dp + dd * g);
                Jk[i * nx + 6] = -sw[i] * d;
            } else {
                de = -dp;
            }
            rk[i] = sw[i] * (y[k * 2 + i] - target);    /* (4.41e) */
            Jk[i * nx + 0] = sw[i] * Jy[k * 4 + i * 2 + 0];
            Jk[i * nx + 1] = sw[i] * Jy[k * 4 + i * 2 + 1];
            Jk[i * nx + 4] = sw[i] * de;
        }
        rk[2] = sw[2] * (x[4] - theta_f);               /* (5.4) */
        Jk[2 * nx + 4] = sw[2];
    }
}
"""


class _CompiledNodeResiduals:
    """node_residuals' rows 0..2 for the horizon's K nodes in one C call on fixed buffers
    (ocp/codegen.py's load_c_library); ``ok`` False without a C compiler."""

    def __init__(self, K: int, nx: int, nres: int, admittance: bool, sqrt_w: np.ndarray,
                 theta_final: float):
        lib = load_c_library("mpfc_node_residuals", _SOURCE)
        self.ok = lib is not None
        if not self.ok:
            return
        self.K = K
        self.X, self.y, self.Jy = np.zeros((K, nx)), np.zeros((K, 2)), np.zeros((K, 2, 2))
        self.T = np.zeros((4, K, 2))
        self.r, self.Jr = np.zeros((K, nres)), np.zeros((K, nres, nx))
        self._sw = np.array(sqrt_w, dtype=float)
        ptr = [ctypes.c_void_p(a.ctypes.data)
               for a in (self.X, self.y, self.Jy, self.T, self._sw)]
        out = [ctypes.c_void_p(a.ctypes.data) for a in (self.r, self.Jr)]
        self._call = (lib.mpfc_node_residuals,
                      (ctypes.c_int(K), ctypes.c_int(nx), ctypes.c_int(nres),
                       ctypes.c_int(int(admittance)), *ptr, ctypes.c_double(theta_final),
                       *out))

    def __call__(self, Xk, y, Jy, terms):
        """r, Jr (new arrays) from the nodes, h(q), dh/dq and the path terms."""
        self.X[...], self.y[...], self.Jy[...] = Xk, y, Jy
        T = self.T
        for i, term in enumerate(terms):
            T[i] = term
        f, args = self._call
        f(*args)
        return self.r.copy(), self.Jr.copy()


class OcpCost:
    """Residuals of (5.4) [and (3.31)] at the nodes, with their exact Jacobians."""

    def __init__(self, settings, direction: ForceDirection, model: OcpModel):
        self.s = settings
        self.direction = direction
        self.path = direction.path
        self.model = model
        self.with_admittance = model.admittance is not None
        self._sqrt_w = np.sqrt(np.asarray(settings.weights_w, dtype=float))
        self._sqrt_r = np.sqrt(np.asarray(settings.weights_r, dtype=float))
        self.n_res_state = 3  # (e1, e2, theta - theta_f)
        self.n_res_input = 3  # (u2, u4, v)
        n_param = model.n_param
        # Input reference w_ref = S_ref p of the input cost (input_residual).
        self.input_reference_jacobian = np.zeros((model.nu, n_param))
        if settings.input_reference == "held_force":
            self.input_reference_jacobian[0:2, P_TAU] = -np.eye(2)  # u_ref = -tau_ext
        elif settings.input_reference != "zero":
            raise ValueError(f"input_reference: {settings.input_reference!r} is not "
                             "held_force | zero")
        # Predictive impedance (3.31): one more residual row a node, the force error.
        self.force_residual = settings.force_weight > 0.0
        #: d r_x / d p of every node (the force row depends on the measured f and depth).
        self.residual_parameter_jacobian = np.zeros((self.n_res_state, n_param))
        if self.force_residual:
            if self.with_admittance:
                raise ValueError("the force-error residual (3.31) replaces the admittance")
            self.n_res_state = 4  # (e1, e2, theta - theta_f, F_d - f^)
            self._sqrt_wf = float(np.sqrt(settings.force_weight))
            self.residual_parameter_jacobian = np.zeros((4, n_param))
            self.residual_parameter_jacobian[3, P_FORCE] = -self._sqrt_wf  # d r_f / d f
            self.residual_parameter_jacobian[3, P_DEPTH] = (
                self._sqrt_wf * settings.assumed_stiffness)  # d r_f / d delta_0
        compiled = _CompiledNodeResiduals(settings.horizon_steps, model.nx, self.n_res_state,
                                          self.with_admittance, self._sqrt_w,
                                          settings.theta_final)
        self._compiled = compiled if compiled.ok else None

    # -- state residuals --------------------------------------------------------------------
    def node_residuals(self, Xk: np.ndarray, y: np.ndarray, Jy: np.ndarray, p: np.ndarray):
        """r_x (K, n_res_state) and dr_x/dx (K, n_res_state, nx) at the nodes Xk (K, nx),
        from the outputs y = h(q) (K, 2) and dh/dq (K, 2, 2) given. The horizon's N nodes
        (the RTI's linearization) in one compiled call, when a C compiler is there."""
        compiled = self._compiled
        if compiled is not None and len(Xk) == compiled.K:
            theta = Xk[:, 4]
            terms = (self.direction.path_terms(theta) if self.with_admittance
                     else (self.path.position(theta), self.path.first(theta)))
            r, Jr = compiled(Xk, y, Jy, terms)
            if self.force_residual:
                self._force_rows(theta, y, Jy, r, Jr, p)
            return r, Jr
        return self._node_residuals_numpy(Xk, y, Jy, p)

    def _node_residuals_numpy(self, Xk, y, Jy, p):
        """node_residuals in numpy (any K; the compiled call's reference)."""
        theta = Xk[:, 4]
        sw = self._sqrt_w
        sw2 = sw[0:2]
        K = len(Xk)
        r = np.empty((K, self.n_res_state))
        Jr = np.zeros((K, self.n_res_state, self.model.nx))
        # the path terms of all K nodes at once (paths.py's vectorized / closed forms),
        # the products written into r and Jr in place
        if not self.with_admittance:
            target, de_dtheta = self.path.position(theta), -self.path.first(theta)
        else:
            gamma = Xk[:, 6, None]
            pp, dp, d, dd = self.direction.path_terms(theta)
            target = pp + d * gamma  # (4.39)
            de_dtheta = -(dp + dd * gamma)
            np.multiply(-sw2, d, out=Jr[:, 0:2, 6])
        np.multiply(sw2, y - target, out=r[:, 0:2])  # (4.41e)
        np.multiply(sw[2], theta - self.s.theta_final, out=r[:, 2])  # (5.4)
        np.multiply(sw[0:2, None], Jy, out=Jr[:, 0:2, 0:2])
        np.multiply(sw2, de_dtheta, out=Jr[:, 0:2, 4])
        Jr[:, 2, 4] = sw[2]
        if self.force_residual:
            self._force_rows(theta, y, Jy, r, Jr, p)
        return r, Jr

    def _force_rows(self, theta, y, Jy, r, Jr, p) -> None:
        """Predictive impedance (3.31): r_f = sqrt(w_f) (F_d - f^_k), the force predicted by
        the spring model from the measured one, f^_k = f + k^_e (delta_k - delta_0), with
        delta = d(theta)^T (h(q) - p(theta)) the depth along d (delta_0 at the measurement).
        With the path-error rows, the steady state trades force against position as (3.25):
        f = F_d w_f k^_e k_e / (w_1 + w_f k^_e k_e) on a spring k_e whose surface is the path."""
        s, sf = self.s, self._sqrt_wf
        pp, dp, d, dd = self.direction.path_terms(theta)
        off = y - pp
        depth = np.sum(d * off, axis=1)
        k = s.assumed_stiffness
        r[:, 3] = sf * (s.desired_force - p[P_FORCE] - k * (depth - p[P_DEPTH]))
        Jr[:, 3, 0:2] = -sf * k * np.einsum("ki,kij->kj", d, Jy)
        Jr[:, 3, 4] = -sf * k * (np.sum(dd * off, axis=1) - np.sum(d * dp, axis=1))

    def state_residual(self, x: np.ndarray, p: np.ndarray, jacobian: bool = True):
        """r_x and dr_x/dx at one node."""
        y, Jy = self.model.output(x[0:2])
        r, Jr = self.node_residuals(x[None], y[None], Jy[None], p)
        return (r[0], Jr[0]) if jacobian else r[0]

    def path_error(self, x: np.ndarray) -> np.ndarray:
        """e = h(q) - p~(theta, gamma) (4.41e); gamma = 0 without admittance (2.26)."""
        gamma = x[6] if self.with_admittance else 0.0
        return self.model.output(x[0:2])[0] - self.direction.updated_path(x[4], gamma)

    # -- input residuals --------------------------------------------------------------------
    def input_reference(self, p: np.ndarray) -> np.ndarray:
        """w_ref = (u_ref, 0) of the input cost. ``held_force``: u_ref = -J(q_0)^T f, the
        torque that holds the measured force (Remark 5.1). Measured from u = 0 (``zero``, the
        literal (5.4)), the held torque's share of R makes every path acceleration whose
        torque adds to it cost at first order, while the timing-law term gains only at second
        order over the short horizon: on circle_force the tool brakes to rest at
        theta = -5.46 and stays there (issue 11)."""
        return self.input_reference_jacobian @ p

    def input_residual(self, w: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r_w = sqrt(R) (w - w_ref) and its (constant) Jacobian (5.4)."""
        return self._sqrt_r * (w - self.input_reference(p)), np.diag(self._sqrt_r)

    def __call__(self, X: np.ndarray, W: np.ndarray, p: np.ndarray) -> float:
        """J = period * (sum_{k=0}^{N} ||r_x(x_k)||^2 + sum_{k=0}^{N-1} ||r_w(w_k)||^2)."""
        total = sum(float(np.sum(self.state_residual(x, p, False) ** 2)) for x in X)
        total += float(np.sum((self._sqrt_r * (W - self.input_reference(p))) ** 2))
        return self.s.period_s * total
