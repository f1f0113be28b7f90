"""A seven-joint scenario's force direction: mpfc_drake.task's force_direction."""

from mpfc_drake.task import force_direction

__all__ = ["force_direction"]
