"""Compile a CasADi function to C and call it through ctypes on preallocated buffers.

Why by hand: the thesis's controller runs ACADO-generated C code. CasADi (ACADO's
successor) generates the C code of an expression and of its exact derivatives, but calling
a CasADi Function from Python costs about 30 us of argument conversion per call, a large
part of the 0.5 ms budget of a controller step. Compiled once with the system C compiler
and called through ctypes on fixed numpy buffers, a call costs a few microseconds.

The shared library is cached by the hash of its C source and the machine's architecture
(platform.machine(); in $MPFC_DRAKE_CACHE, default ~/.cache/mpfc_drake), with the sha256 of
the library itself beside it (NAME.so.sha256): a truncated or corrupted library (which would
crash the process when loaded) fails the check and is rebuilt. A library that passes the
check but does not load (a compiler that wrote a bad one: its checksum matches) is deleted
and rebuilt once; if the rebuilt one does not load either, CodegenError says so. An
unwritable cache falls back to a per-user temporary one, with one warning. Without a C
compiler the function runs in CasADi's virtual machine (same numbers, slower), and a
warning says so once. Compiling is done when a controller is built (its solvers load every
library they use then), with one line on stderr the first time a process compiles.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

log = logging.getLogger(__name__)
_warned = False
_cache_warned = False
_announced = False


class CodegenError(RuntimeError):
    """A compiled library that cannot be loaded even after it was rebuilt."""


def cache_dir() -> Path:
    return Path(os.environ.get("MPFC_DRAKE_CACHE", Path.home() / ".cache" / "mpfc_drake"))


def _writable(folder: Path) -> bool:
    """Whether ``folder`` exists (created if needed) and accepts a new file (tried: as root,
    os.access says yes to a read-only file system)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def writable_cache_dir() -> Path:
    """cache_dir() if writable, else a per-user temporary cache (one warning per process)."""
    global _cache_warned
    folder = cache_dir()
    if _writable(folder):
        return folder
    fallback = Path(tempfile.gettempdir()) / f"mpfc_drake_cache_{os.getuid()}"
    if not _cache_warned:
        log.warning("cache %s is not writable: compiled models go to %s", folder, fallback)
        _cache_warned = True
    fallback.mkdir(mode=0o700, parents=True, exist_ok=True)
    return fallback


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _verified(target: Path) -> bool:
    """The cached library exists and matches the sha256 stored beside it."""
    stamp = target.with_name(target.name + ".sha256")
    try:
        return target.is_file() and stamp.read_text().strip() == _file_sha256(target)
    except OSError:
        return False


def _compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


DEFAULT_FLAGS = ("-O2",)
#: The hand-written loops' flags (condensing, preparation, residuals, Riccati): vectorized for
#: this CPU, but without contracting a * b + c into a fused multiply-add
#: (``-ffp-contract=off``) and without reassociating sums (no ``-ffast-math``), so every
#: result equals the -O2 build's to the last bit; the seven-joint shift-and-prepare takes
#: 8-16 % less time, a seven-joint Riccati pass at N = 80 37 % less
#: (benchmarks/bench_vectorized_builds.py).
VECTOR_FLAGS = ("-O3", "-march=native", "-ffp-contract=off")


def _cpu() -> str:
    """The processor's model name (Linux) or its architecture: part of the cache key of a
    library built with other flags (a -march=native library never loads on another CPU)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def _build(function: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> ctypes.CDLL | None:
    """The compiled shared library of ``function``, from the cache if present."""
    name = function.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_int": "long long int"})
    gen.add(function)
    return load_c_library(name, gen.dump(), flags)


def library_filename(name: str, source: str, flags: tuple[str, ...] = DEFAULT_FLAGS) -> str:
    """The cache's file name of a library: NAME_<hash of the source, the architecture [, the
    flags and the CPU when not the default]>.so."""
    parts = [source, platform.machine()]
    key = "\n".join(parts if tuple(flags) == DEFAULT_FLAGS else [*parts, *flags, _cpu()])
    return f"{name}_{hashlib.sha256(key.encode()).hexdigest()[:16]}.so"


def load_c_library(name: str, source: str,
                   flags: tuple[str, ...] = DEFAULT_FLAGS) -> ctypes.CDLL | None:
    """The shared library of the C ``source`` compiled with ``flags`` (once, cached by the
    hash of the source and the machine's architecture [, the flags and the CPU when not the
    default] and checked by its sha256), or None without a working C compiler or when the
    flags fail to compile. A cached library that does not load is rebuilt once; CodegenError
    if the rebuilt one does not load either."""
    global _warned
    flags = tuple(flags)
    filename = library_filename(name, source, flags)
    target = cache_dir() / filename
    failed = False  # a library that passed its sha256 check did not load
    if _verified(target):
        lib = _load(target)
        if lib is not None:
            return lib
        failed = True
    cc = _compiler()
    if cc is None:
        if not _warned:
            log.warning("no C compiler found: the RTI runs in CasADi's VM and numpy (slower)")
            _warned = True
        return None
    target = writable_cache_dir() / filename
    stamp = target.with_name(target.name + ".sha256")
    if target.exists() and stamp.exists() and not _verified(target):
        log.warning("cached %s fails its sha256 check: rebuilding it", target)
    if not failed and _verified(target):
        lib = _load(target)
        if lib is not None:
            return lib
        failed = True
    for _ in range(1 if failed else 2):  # after a library that does not load: one rebuild
        if not _compile(cc, name, source, target, flags):
            return None
        lib = _load(target)
        if lib is not None:
            return lib
        if not failed:
            log.warning("%s, just built by %s, does not load: rebuilding it once", target, cc)
            failed = True
    raise CodegenError(f"{name}: the library {cc} builds ({target.name}) does not load, "
                       f"rebuilt once: check the C compiler (CC={cc})")


def load_vectorized_library(name: str, source: str) -> ctypes.CDLL | None:
    """load_c_library with VECTOR_FLAGS; if they fail to compile, the default build."""
    lib = load_c_library(name, source, VECTOR_FLAGS)
    return lib if lib is not None else load_c_library(name, source)


def _load(target: Path) -> ctypes.CDLL | None:
    """The library at ``target``, or None (and the file and its stamp deleted) if it does
    not load (a bad library with a matching checksum: the compiler wrote it so)."""
    try:
        return ctypes.CDLL(str(target))
    except OSError as e:
        log.warning("cached %s does not load (%s): deleting it", target, str(e)[:200])
        _discard(target)
        return None


def _discard(target: Path) -> None:
    for path in (target, target.with_name(target.name + ".sha256")):
        try:
            path.unlink()
        except OSError:
            pass


def _announce(name: str, target: Path) -> None:
    """One line on stderr the first time this process compiles (a cold cache)."""
    global _announced
    if not _announced:
        print(f"compiling the controller's generated C code ({name}, ...) into "
              f"{target.parent}: once per cache", file=sys.stderr, flush=True)
        _announced = True


def _compile(cc: str, name: str, source: str, target: Path,
             flags: tuple[str, ...] = DEFAULT_FLAGS) -> bool:
    _announce(name, target)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{name}.c"
        src.write_text(source)
        out = Path(tmp) / target.name
        proc = subprocess.run([cc, *flags, "-shared", "-fPIC", str(src), "-o", str(out),
                               "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            log.warning("compiling %s with %s failed: %s", name, " ".join(flags),
                        proc.stderr.strip()[:200])
            return False
        part = target.parent / f"{target.name}.{os.getpid()}.part"
        stamp = target.with_name(target.name + ".sha256")
        stamp_part = target.parent / f"{stamp.name}.{os.getpid()}.part"
        shutil.move(str(out), str(part))
        stamp_part.write_text(_file_sha256(part) + "\n")
        # atomic renames: a concurrent build never loads half a file; the stamp goes first,
        # so a reader that sees the new library can check it
        os.replace(stamp_part, stamp)
        os.replace(part, target)
    return True


class CompiledFunction:
    """Dense-input, dense-output call of a CasADi function: ``outputs = f(*inputs)``.

    Inputs are copied into fixed buffers (column-major, as CasADi stores matrices); the
    returned arrays are views of the output buffers, overwritten by the next call.
    ``flags``: the C compiler's flags (default -O2); if they fail to compile, the default
    build, then CasADi's VM. ``self.flags``: those of the build in use (() in the VM).
    """

    def __init__(self, function: ca.Function, compile: bool = True,
                 flags: tuple[str, ...] = DEFAULT_FLAGS):
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense():
                raise ValueError(f"{function.name()}: output {i} must be dense (ca.densify)")
        self.function = function
        self.in_shapes = [function.size_in(i) for i in range(function.n_in())]
        self.out_shapes = [function.size_out(i) for i in range(function.n_out())]
        self._in = [np.zeros(s, order="F") for s in self.in_shapes]
        self._out = [np.zeros(s, order="F") for s in self.out_shapes]
        self.compiled = False
        self.flags: tuple[str, ...] = ()
        lib = _build(function, tuple(flags)) if compile else None
        if lib is None and compile and tuple(flags) != DEFAULT_FLAGS:
            flags = DEFAULT_FLAGS
            lib = _build(function)
        if lib is not None:
            name = function.name()
            self._f = getattr(lib, name)
            sz = [ctypes.c_longlong() for _ in range(4)]
            getattr(lib, f"{name}_work")(*(ctypes.byref(s) for s in sz))
            n_arg, n_res, n_iw, n_w = (max(s.value, 1) for s in sz)
            dbl_p = ctypes.POINTER(ctypes.c_double)
            self._arg = (dbl_p * n_arg)(*[b.ctypes.data_as(dbl_p) for b in self._in])
            self._res = (dbl_p * n_res)(*[b.ctypes.data_as(dbl_p) for b in self._out])
            self._iw = (ctypes.c_longlong * n_iw)()
            self._w = (ctypes.c_double * n_w)()
            self._lib = lib
            self.compiled = True
            self.flags = tuple(flags)

    def c_entry(self) -> tuple[int, int, int, int, int]:
        """For C code that calls the compiled function itself (solvers/preparation.py): (the
        address of its entry, the lengths of its arg and res pointer arrays, the addresses
        of its integer and real work arrays). Only when ``compiled``."""
        entry = ctypes.cast(self._f, ctypes.c_void_p).value
        return (entry, len(self._arg), len(self._res), ctypes.addressof(self._iw),
                ctypes.addressof(self._w))

    def set_input(self, i: int, value: np.ndarray) -> None:
        """Write input ``i``'s buffer (what C code calling the function itself points at,
        input_addresses)."""
        buf = self._in[i]
        buf[...] = np.reshape(value, buf.shape, order="F")

    def input_buffer(self, i: int) -> np.ndarray:
        """Input ``i``'s buffer (column-major, the function's shape of it), for a caller that
        writes it in place before :meth:`evaluate`."""
        return self._in[i]

    def evaluate(self) -> list[np.ndarray]:
        """The call on the inputs as they are in the buffers (set_input, input_buffer):
        views of the output buffers, as a call gives them."""
        if not self.compiled:
            result = self.function(*self._in)
            result = result if isinstance(result, (list, tuple)) else [result]
            return [np.asarray(r.full(), order="F") for r in result]
        if self._f(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self.function.name()}: evaluation failed")
        return self._out

    def input_addresses(self) -> list[int]:
        """The addresses of the input buffers, in the order of the function's inputs."""
        return [b.ctypes.data for b in self._in]

    def __call__(self, *inputs: np.ndarray) -> list[np.ndarray]:
        if not self.compiled:
            result = self.function(*inputs)
            result = result if isinstance(result, (list, tuple)) else [result]
            return [np.asarray(r.full(), order="F") for r in result]
        for buf, value in zip(self._in, inputs, strict=True):
            buf[...] = np.reshape(value, buf.shape, order="F")
        if self._f(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self.function.name()}: evaluation failed")
        return self._out
