"""Former path of the RNEA's derivatives: the code lives in mpfc_drake.arm.rnea_derivatives."""

from mpfc_drake.arm.rnea_derivatives import rnea_derivatives

__all__ = ["rnea_derivatives"]
