"""The ports and timing shared by every controller block (NMPC, impedance baseline).

A scenario swaps controller blocks without touching the wiring: each has the same ports.
"""

from __future__ import annotations

import time
from abc import abstractmethod

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

#: diagnostics column -> its field in a run's log (the planar and the seven-joint logs), in
#: the ``diagnostics`` output's order.
DIAGNOSTIC_FIELDS = {"solve_time": "solve_time", "solver_ok": "solver_ok", "cost": "cost",
                     "iterations": "iterations", "fallbacks": "fallback_count",
                     "saturated": "saturated_count", "feedback_time": "feedback_time",
                     "qp_path": "qp_path", "timing_input": "timing_input",
                     "sensor_faults": "sensor_fault_count"}
#: Layout of the ``diagnostics`` output.
DIAGNOSTICS = tuple(DIAGNOSTIC_FIELDS)
#: Layout of the ``reference`` output.
REFERENCE = ("theta", "theta_dot", "gamma", "gamma_dot")


class ControllerBase(LeafSystem):
    """A sampled controller: one periodic discrete update every ``period_sec``.

    .. pydrake_system::

        name: ControllerBase
        input_ports: [estimated_state, measured_force]
        output_ports: [u, reference, diagnostics]

    At t_k the update reads the estimated state (q, v_est) and the measured force (both
    sampled at t_k by their blocks' unrestricted updates, which Drake runs before discrete
    updates at the same time), computes u_k, and latches it into state: the output holds
    u_k on [t_k, t_k+1), no extra compute delay (as in the thesis's simulations).
    reference: (theta, theta', gamma, gamma') of the controller's own timing law / admittance.
    diagnostics: wall time of the update [s], solver success (1/0), cost, iterations,
    fallbacks so far, torque saturations so far, the feedback-phase time [s] (the latency
    from measurement to u for the real-time iteration; the whole update otherwise), and for
    the real-time iteration how its QP was solved (ocp/solution.py QP_PATHS: 0 unconstrained,
    1 warm active set, 2 library solver, 3 failed; -1 for other controllers), and the
    timing law's input v_k = theta''_k applied with u_k [1/s^2] (2.15) (NaN for controllers
    without a timing law), and the samples so far whose measured force was held as a sensor
    fault.
    """

    def __init__(self, period_sec: float, extra_state_size: int = 0,
                 initial_reference=None, initial_extra=None, n_joints: int = 2,
                 force_size: int = 2):
        """``initial_reference`` (theta, theta', gamma, gamma') and ``initial_extra`` are the
        default context's values (zeros if not given): a controller built for a run starts
        from them in ``Simulator(diagram)`` with no further set-up. ``n_joints`` n: the
        ports estimated_state (q, v_est) (2n) and u (n); ``force_size`` m: measured_force
        (m) [N] (the planar arm: 2, 2)."""
        super().__init__()
        self.period = period_sec
        self._state_port = self.DeclareVectorInputPort("estimated_state", 2 * n_joints)
        self._force_port = self.DeclareVectorInputPort("measured_force", force_size)
        self._u = self.DeclareDiscreteState(n_joints)  # commanded torque u_k [N m]
        ref0 = np.zeros(len(REFERENCE)) if initial_reference is None else initial_reference
        self._ref = self.DeclareDiscreteState(  # timing law + admittance state
            np.asarray(ref0, dtype=float))
        self._diag = self.DeclareDiscreteState(len(DIAGNOSTICS))  # see DIAGNOSTICS
        # Controller-specific memory (warm start, integrators), flattened.
        n_extra = max(extra_state_size, 1)
        extra0 = np.zeros(n_extra) if initial_extra is None else np.asarray(initial_extra,
                                                                           dtype=float)
        if extra0.shape != (n_extra,):
            raise ValueError(f"initial_extra: needs {n_extra} values, got {extra0.shape}")
        self._extra = self.DeclareDiscreteState(extra0)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec, 0.0, self._update)
        self.DeclareStateOutputPort("u", self._u)
        self.DeclareStateOutputPort("reference", self._ref)
        self.DeclareStateOutputPort("diagnostics", self._diag)

    def _update(self, context: Context, discrete: DiscreteValues) -> None:
        x_est = self._state_port.Eval(context)
        f_meas = self._force_port.Eval(context)
        # On entry ``discrete`` holds the context's discrete state (Drake's dispatcher copies
        # it in): read from it, and update the diagnostics in place.
        ref = discrete.get_value(self._ref)
        extra = discrete.get_value(self._extra)
        start = time.perf_counter()
        u, new_ref, new_extra, info = self.compute(context.get_time(), x_est, f_meas, ref, extra)
        elapsed = time.perf_counter() - start
        get = info.get
        ok = get("ok", True)
        feedback = get("feedback_time")
        diag = discrete.get_mutable_value(self._diag)  # a view: written in place, at once
        fallbacks, saturations = diag[4:6].tolist()
        sensor_faults = diag[9]
        diag[:] = (elapsed, float(ok), float(get("cost", 0.0)), float(get("iterations", 0)),
                   fallbacks + float(not ok), saturations + float(get("saturated", False)),
                   elapsed if feedback is None else feedback, float(get("qp_path", -1)),
                   float(get("timing_input", np.nan)),
                   sensor_faults + float(get("sensor_fault", False)))
        discrete.set_value(self._u, u)
        discrete.set_value(self._ref, new_ref)
        discrete.set_value(self._extra, new_extra)

    @abstractmethod
    def compute(self, t: float, x_est: np.ndarray, f_meas: np.ndarray, ref: np.ndarray,
                extra: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """One controller step: return (u_k, reference, extra state, info)."""
