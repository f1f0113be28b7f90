"""Former path of this solver module: the code lives in mpfc_drake.solvers.daqp_c."""

from mpfc_drake.solvers.daqp_c import *  # noqa: F403
