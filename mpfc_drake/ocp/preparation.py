"""Former path of this solver module: the code lives in mpfc_drake.solvers.preparation."""

from mpfc_drake.solvers.preparation import *  # noqa: F403
