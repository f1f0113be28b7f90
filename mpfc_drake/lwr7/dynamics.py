"""Former path of the n-joint arm model: the code lives in mpfc_drake.arm and ocp.horizon."""

from mpfc_drake.arm.discretization import rk4_interval
from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.arm.pinocchio_check import check_against_pinocchio, pinocchio_reference
from mpfc_drake.ocp.horizon import NATIVE_FLAGS, NativeCompiledFunction, horizon_function

__all__ = ["NATIVE_FLAGS", "ArmDynamics", "NativeCompiledFunction", "check_against_pinocchio",
           "horizon_function", "pinocchio_reference", "rk4_interval"]
