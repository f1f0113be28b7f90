"""The NMPC block with the adaptive admittance: gamma_d follows the online stiffness estimate."""

from __future__ import annotations

from pydrake.systems.framework import Context, DiscreteValues

from mpfc_drake.admittance import nominal_reference
from mpfc_drake.systems.nmpc import NmpcController


class AdaptiveNmpcController(NmpcController):
    """NmpcController whose admittance reference is a per-solve parameter (admittance.kind
    adaptive): at t_k, gamma_d = s^ + F_d / k^_e (4.30) from the estimator's outputs, clipped
    to admittance.gamma_bounds.

    .. pydrake_system::

        name: AdaptiveNmpcController
        input_ports:
        - estimated_state
        - measured_force
        - stiffness_estimate
        - surface_estimate
        output_ports:
        - u
        - reference
        - diagnostics
        - predicted_trajectory
    """

    def __init__(self, ocp, *args, **kwargs):
        super().__init__(ocp, *args, **kwargs)
        self.gamma_reference = ocp.nominal_gamma_reference
        self._k_port = self.DeclareVectorInputPort("stiffness_estimate", 1)
        self._s_port = self.DeclareVectorInputPort("surface_estimate", 1)

    def _update(self, context: Context, discrete: DiscreteValues) -> None:
        k_hat = float(self._k_port.Eval(context)[0])
        s_hat = float(self._s_port.Eval(context)[0])
        a, (lo, hi) = self.ocp.admittance, self.ocp.s.gamma_bounds
        # (4.30); kept within the gamma bounds, where the admittance state must stay (4.41f);
        # the p of this update's solve (NmpcController.compute)
        self.gamma_reference = min(max(nominal_reference(a.desired_force_N, k_hat, s_hat),
                                       lo), hi)
        super()._update(context, discrete)
