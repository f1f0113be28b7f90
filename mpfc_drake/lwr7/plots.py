"""The seven-joint names of either arm's run figures (mpfc_drake/plots/run.py: lwr7.png,
lwr7_criteria.png)."""

from mpfc_drake.metrics import force_angle_to_normal_deg
from mpfc_drake.plots.run import check_log, plot_lwr7_run

__all__ = ["check_log", "force_angle_to_normal_deg", "plot_lwr7_run"]
