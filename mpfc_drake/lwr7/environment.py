"""The seven-joint arm's contact block: mpfc_drake.systems.environment's ToolContact with a
ball or a table (SurfaceContact)."""

from mpfc_drake.systems.environment import SURFACE_LAWS, SurfaceContact

__all__ = ["SURFACE_LAWS", "SurfaceContact"]
