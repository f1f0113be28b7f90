"""The seven-joint names of either arm's figures of merit (mpfc_drake/metrics.py)."""

from mpfc_drake.metrics import (
    CONTACT_THRESHOLD_N,
    FORCE_WINDOW_S,
    PATH_ERROR_AFTER_S,
    limit_ratios,
    normal_force,
    path_errors,
    summarize,
)

#: The summary of a seven-joint run (its 3-D task): metrics.summarize.
summarize_lwr7 = summarize

__all__ = ["CONTACT_THRESHOLD_N", "FORCE_WINDOW_S", "PATH_ERROR_AFTER_S", "limit_ratios",
           "normal_force", "path_errors", "summarize_lwr7"]
