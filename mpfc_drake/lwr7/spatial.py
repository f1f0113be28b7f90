"""Former path of the spatial algebra: the code lives in mpfc_drake.arm.spatial_algebra."""

from mpfc_drake.arm.spatial_algebra import (
    KinematicTree,
    act_force,
    act_inertia,
    act_inv_motion,
    axis_rotation,
    force_cross,
    motion_cross,
    skew,
)

__all__ = ["KinematicTree", "act_force", "act_inertia", "act_inv_motion", "axis_rotation",
           "force_cross", "motion_cross", "skew"]
