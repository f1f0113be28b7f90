"""Former path of this solver module: the code lives in mpfc_drake.solvers.nlp."""

from mpfc_drake.solvers.nlp import *  # noqa: F403
