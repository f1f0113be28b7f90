"""A seven-joint scenario's task: mpfc_drake.task's Lwr7Task and make_lwr7_task."""

from mpfc_drake.task import START_LIMIT_MARGIN_RAD, START_TOLERANCE_M, Lwr7Task
from mpfc_drake.task import make_lwr7_task as make_task

__all__ = ["START_LIMIT_MARGIN_RAD", "START_TOLERANCE_M", "Lwr7Task", "make_task"]
