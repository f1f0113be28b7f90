"""Former path of this solver module: the code lives in mpfc_drake.solvers.condensing."""

from mpfc_drake.solvers.condensing import *  # noqa: F403
