"""A package's names resolved on first access (PEP 562), so that importing one light
submodule of it (mpfc_drake.sweep.forkserver, mpfc_drake.plots.processes) does not import
what its other modules need (pydrake, Dask, matplotlib)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any


def lazy_getattr(package: str, module_of: Mapping[str, str],
                 modules: Sequence[str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: a name of ``module_of`` from its submodule,
    a submodule of ``modules`` itself (``package.run`` before anything imported it)."""

    def __getattr__(name: str) -> Any:
        if name in module_of:
            return getattr(importlib.import_module(f"{package}.{module_of[name]}"), name)
        if name in modules:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
