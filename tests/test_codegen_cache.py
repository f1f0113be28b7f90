"""The generated-code cache: a library that does not load (its checksum matches: the compiler
wrote it so) is rebuilt once, then a clear error; the key holds the machine's architecture."""

from __future__ import annotations

import ctypes
import os
import platform
import stat
from pathlib import Path

import numpy as np
import pytest

from mpfc_drake.ocp import codegen

SOURCE = "double mpfc_cache_probe(double x) { return 2.0 * x; }\n"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    if codegen._compiler() is None:
        pytest.skip("no C compiler")
    folder = tmp_path / "cache"
    monkeypatch.setenv("MPFC_DRAKE_CACHE", str(folder))
    return folder


def _bad_compiler(tmp_path: Path) -> str:
    """A 'compiler' that writes a file that is no shared library where -o points."""
    script = tmp_path / "badcc"
    script.write_text('#!/bin/sh\nwhile [ "$#" -gt 0 ]; do if [ "$1" = "-o" ]; then '
                      'shift; echo "not an ELF file" > "$1"; fi; shift; done\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return str(script)


def _probe(lib) -> float:
    f = lib.mpfc_cache_probe
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    return f(3.0)


def _poison(cache: Path, name: str) -> Path:
    """The cache entry of ``name`` as a bad compiler leaves it: no shared library, with a
    stamp that matches (never loaded in this process: a loaded library is mapped)."""
    so = cache / codegen.library_filename(name, SOURCE)
    so.parent.mkdir(parents=True, exist_ok=True)
    so.write_bytes(b"garbage, not an ELF file\n")
    so.with_name(so.name + ".sha256").write_text(codegen._file_sha256(so) + "\n")
    return so


def test_a_poisoned_entry_is_rebuilt_once(cache, caplog):
    so = _poison(cache, "mpfc_probe_a")
    assert codegen._verified(so)  # the checksum alone cannot tell
    lib = codegen.load_c_library("mpfc_probe_a", SOURCE)
    assert _probe(lib) == 6.0
    assert "does not load" in caplog.text
    assert codegen._verified(so) and so.read_bytes()[:4] == b"\x7fELF"


def test_a_compiler_writing_bad_libraries_gives_one_clear_error(cache, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", _bad_compiler(tmp_path))
    with pytest.raises(codegen.CodegenError, match=r"mpfc_probe_b: the library .*badcc builds"
                                                   r" .* does not load, rebuilt once"):
        codegen.load_c_library("mpfc_probe_b", SOURCE)
    assert not list(cache.glob("*.so"))  # nothing bad left in the cache


def test_a_poisoned_entry_and_a_bad_compiler_error_after_one_rebuild(cache, tmp_path,
                                                                     monkeypatch):
    _poison(cache, "mpfc_probe_c")
    calls = []
    real = codegen._compile
    monkeypatch.setattr(codegen, "_compile", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setenv("CC", _bad_compiler(tmp_path))
    with pytest.raises(codegen.CodegenError, match="rebuilt once"):
        codegen.load_c_library("mpfc_probe_c", SOURCE)
    assert len(calls) == 1


def test_the_cache_key_holds_the_architecture(cache, monkeypatch):
    codegen.load_c_library("mpfc_probe_d", SOURCE)
    monkeypatch.setattr(platform, "machine", lambda: "another_arch")
    codegen.load_c_library("mpfc_probe_d", SOURCE)
    assert len(list(cache.glob("mpfc_probe_d_*.so"))) == 2


def test_a_cold_cache_compiles_with_one_line(cache, capsys, monkeypatch):
    monkeypatch.setattr(codegen, "_announced", False)
    codegen.load_c_library("mpfc_probe_e", SOURCE)
    codegen.load_c_library("mpfc_probe_f", SOURCE.replace("2.0", "3.0"))
    err = capsys.readouterr().err
    assert err.count("compiling the controller's generated C code") == 1, err
    codegen.load_c_library("mpfc_probe_e", SOURCE)  # cached: silent
    assert capsys.readouterr().err == ""
    assert os.environ["MPFC_DRAKE_CACHE"] in err


@pytest.mark.parametrize("solver", ["rti", "snopt"])
def test_a_cold_cache_compiles_when_the_controller_is_built_never_in_a_sample(cache,
                                                                            monkeypatch,
                                                                            solver):
    from mpfc_drake.config import load_scenario
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.simulate import simulate

    compiled = []
    real = codegen._compile
    monkeypatch.setattr(codegen, "_compile",
                        lambda cc, name, *a, **k: compiled.append(name) or real(cc, name, *a,
                                                                                **k))
    scenario = load_scenario("circle_force", [f"controller.solver={solver}",
                                              "simulation.duration=0.03"])
    parts = make_diagram(scenario)
    assert compiled  # the cache was cold: the build compiled
    built = list(compiled)
    result = simulate(scenario, parts=parts)
    assert compiled == built, f"compiled during the run: {compiled[len(built):]}"
    assert result.summary["solver_failures"] == 0


_AXPY = r"""
void mpfc_axpy_rows(int n, int m, const double *a, const double *x, double *y)
{
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) y[i * m + j] += a[i] * x[i * m + j] + 0.1 * x[j];
}
"""


def test_vectorized_build_gives_the_default_builds_numbers(cache):
    """VECTOR_FLAGS vectorize without fused multiply-adds or reassociation: the same bits
    as the -O2 build on a loop the compiler vectorizes (a * b + c, whose contraction into
    an FMA would round once instead of twice)."""
    rng = np.random.default_rng(0)
    n, m = 37, 23
    a, x = rng.standard_normal(n), rng.standard_normal(n * m)
    out = {}
    for flags in (codegen.DEFAULT_FLAGS, codegen.VECTOR_FLAGS):
        lib = codegen.load_c_library("mpfc_axpy_probe", _AXPY, flags)
        y = np.ones(n * m) / 3.0
        f = lib.mpfc_axpy_rows
        f.argtypes = [ctypes.c_int, ctypes.c_int] + [ctypes.c_void_p] * 3
        f(n, m, a.ctypes.data, x.ctypes.data, y.ctypes.data)
        out[flags] = y
    assert np.array_equal(out[codegen.DEFAULT_FLAGS], out[codegen.VECTOR_FLAGS])


def test_vectorized_library_falls_back_to_the_default_build(cache, monkeypatch, caplog):
    """Flags the compiler refuses: load_vectorized_library loads the -O2 build instead."""
    monkeypatch.setattr(codegen, "VECTOR_FLAGS", ("-fno-such-flag-mpfc",))
    lib = codegen.load_vectorized_library("mpfc_probe_vec", SOURCE)
    assert _probe(lib) == 6.0
    assert (cache / codegen.library_filename("mpfc_probe_vec", SOURCE)).is_file()
