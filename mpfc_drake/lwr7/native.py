"""The seven-joint horizon function's compiler flags (default -O3 -march=native).

The seven-joint horizon function is one long straight-line C body; with ``-O3
-march=native`` (vectorized, fused multiply-add) it runs 19 % faster than with codegen's
``-O2`` (benchmarks/bench_lwr7_model.py: 230 -> 187 us for N = 10), its numbers equal to
rounding (5.9e-14 relative). The build is codegen's (ocp/codegen.py, its ``flags``
argument): cached under a name that hashes the C source, the flags and this machine's CPU
(a -march=native library never loads on another processor); if the flags fail, codegen's
own -O2 build, then CasADi's virtual machine.
"""

from __future__ import annotations

import casadi as ca

from mpfc_drake.ocp import codegen

NATIVE_FLAGS = ("-O3", "-march=native")


class NativeCompiledFunction(codegen.CompiledFunction):
    """codegen.CompiledFunction (same call, same buffers) built with ``flags``."""

    def __init__(self, function: ca.Function, compile: bool = True,
                 flags: tuple[str, ...] = NATIVE_FLAGS):
        super().__init__(function, compile, flags)
