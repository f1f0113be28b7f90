"""Former path of this solver module: the code lives in mpfc_drake.solvers.qp."""

from mpfc_drake.solvers.qp import *  # noqa: F403
