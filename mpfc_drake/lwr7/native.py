"""ocp/codegen.py's compiled call, built with other compiler flags (default -O3 -march=native).

The seven-joint horizon function is one long straight-line C body; with ``-O3
-march=native`` (vectorized, fused multiply-add) it runs 19 % faster than with codegen's
``-O2`` (benchmarks/bench_lwr7_model.py: 230 -> 187 us for N = 10), its numbers equal to
rounding (5.9e-14 relative). codegen.py is shared, so the flags live here: the library is
cached beside codegen's, under a name that hashes the C source, the flags and this
machine's CPU (a -march=native library never loads on another processor). If that build
fails, the function falls back to codegen's own build, then to CasADi's virtual machine.

To fold into codegen.py later: a ``flags`` argument of CompiledFunction; then this module
goes.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from mpfc_drake.ocp import codegen

log = logging.getLogger(__name__)
NATIVE_FLAGS = ("-O3", "-march=native")


def _cpu() -> str:
    """The processor's model name (Linux) or its architecture."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def _library(function: ca.Function, flags: tuple[str, ...]) -> ctypes.CDLL | None:
    """The shared library of ``function`` built with ``flags``, from the cache if present."""
    cc = codegen._compiler()
    if cc is None:
        return None
    name = function.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_int": "long long int"})
    gen.add(function)
    source = gen.dump()
    key = "\n".join([source, *flags, _cpu()])
    target = codegen.writable_cache_dir() / (
        f"{name}_{hashlib.sha256(key.encode()).hexdigest()[:16]}.so")
    if not codegen._verified(target):
        with tempfile.TemporaryDirectory() as tmp:
            src, out = Path(tmp) / f"{name}.c", Path(tmp) / target.name
            src.write_text(source)
            proc = subprocess.run([cc, *flags, "-shared", "-fPIC", str(src), "-o", str(out),
                                   "-lm"], capture_output=True, text=True)
            if proc.returncode != 0:
                log.warning("compiling %s with %s failed: %s", name, " ".join(flags),
                            proc.stderr.strip()[:200])
                return None
            part = target.with_name(f"{target.name}.{os.getpid()}.part")
            stamp = target.with_name(f"{target.name}.sha256")
            stamp_part = target.with_name(f"{stamp.name}.{os.getpid()}.part")
            shutil.move(str(out), str(part))
            stamp_part.write_text(codegen._file_sha256(part) + "\n")
            os.replace(stamp_part, stamp)  # the stamp first, as codegen does
            os.replace(part, target)
    return ctypes.CDLL(str(target))


class NativeCompiledFunction(codegen.CompiledFunction):
    """codegen.CompiledFunction (same call, same buffers) built with ``flags``."""

    def __init__(self, function: ca.Function, compile: bool = True,
                 flags: tuple[str, ...] = NATIVE_FLAGS):
        lib = _library(function, tuple(flags)) if compile else None
        if lib is None:  # codegen's own build (-O2), or the VM when compile is False
            super().__init__(function, compile)
            self.flags: tuple[str, ...] = ("-O2",) if self.compiled else ()
            return
        super().__init__(function, compile=False)
        name = function.name()
        self._f = getattr(lib, name)
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{name}_work")(*(ctypes.byref(s) for s in sizes))
        n_arg, n_res, n_iw, n_w = (max(s.value, 1) for s in sizes)
        dbl_p = ctypes.POINTER(ctypes.c_double)
        self._arg = (dbl_p * n_arg)(*[b.ctypes.data_as(dbl_p) for b in self._in])
        self._res = (dbl_p * n_res)(*[b.ctypes.data_as(dbl_p) for b in self._out])
        self._iw = (ctypes.c_longlong * n_iw)()
        self._w = (ctypes.c_double * n_w)()
        self._lib = lib
        self.compiled = True
        self.flags = tuple(flags)

