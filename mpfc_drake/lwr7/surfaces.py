"""The seven-joint environments' rigid geometry, a ball and a table: mpfc_drake.paths's."""

from mpfc_drake.paths import Ball, Table

__all__ = ["Ball", "Table"]
