"""The seven-joint names of either arm's figures of merit (mpfc_drake/metrics.py)."""

from mpfc_drake.metrics import (
    CONTACT_THRESHOLD_N,
    FORCE_WINDOW_S,
    PATH_ERROR_AFTER_S,
    limit_ratios,
    normal_force,
    path_errors,
    summarize_lwr7,
)

__all__ = ["CONTACT_THRESHOLD_N", "FORCE_WINDOW_S", "PATH_ERROR_AFTER_S", "limit_ratios",
           "normal_force", "path_errors", "summarize_lwr7"]
