"""Former path of this solver module: the code lives in mpfc_drake.solvers.rti."""

from mpfc_drake.solvers.rti import *  # noqa: F403
