"""Former path of this solver module: the code lives in mpfc_drake.solvers.riccati."""

from mpfc_drake.solvers.riccati import *  # noqa: F403
