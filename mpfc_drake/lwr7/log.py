"""The seven-joint names of either arm's log (mpfc_drake/log.py): loggers on an
Lwr7Station's ports, their records as one dict, log.npz."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from mpfc_drake.assembly import add_loggers
from mpfc_drake.log import read_loggers, write_log

__all__ = ["add_lwr7_loggers", "collect_lwr7_log", "write_log"]


def add_lwr7_loggers(builder: DiagramBuilder, station, period_s: float
                     ) -> dict[str, VectorLogSink]:
    """VectorLogSinks on the station's ports (add_loggers without a controller), each
    sampling every ``period_s`` [s] (> 0)."""
    if not period_s > 0.0:
        raise ValueError(f"log period: must be > 0 s, got {period_s}")
    return add_loggers(builder, station, None, period_s=period_s)


def collect_lwr7_log(loggers: dict[str, VectorLogSink], root_context: Context, n: int = 7
                     ) -> dict[str, np.ndarray]:
    """The logged samples as mpfc_drake/log.py's dict (the joint count ``n`` is the logged
    state's)."""
    return read_loggers(loggers, root_context)
