"""Former path of the analytic route's compiler flags: the code lives in mpfc_drake.ocp.horizon."""

from mpfc_drake.ocp.horizon import NATIVE_FLAGS, NativeCompiledFunction

__all__ = ["NATIVE_FLAGS", "NativeCompiledFunction"]
