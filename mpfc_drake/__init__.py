"""mpfc-drake: model predictive path following with force feedback on Drake."""

import importlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

__version__ = "0.1.0"

#: The source tree's root (models/ and diagrams/ live beside the package there).
REPO_ROOT = Path(__file__).resolve().parents[1]
#: Where an installed wheel keeps its copy of models/ and diagrams/ (setup.py).
PACKAGE_DATA = Path(__file__).resolve().parent / "_data"


def _data_dir(name: str) -> Path:
    packaged = PACKAGE_DATA / name
    return packaged if packaged.is_dir() else REPO_ROOT / name


#: The URDFs (models/).
MODELS_DIR = _data_dir("models")
#: The scenario files (diagrams/*.yaml, diagrams/safety/*.yaml).
DIAGRAMS_DIR = _data_dir("diagrams")


def lazy_getattr(package: str, module_of: Mapping[str, str],
                 modules: Sequence[str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package`` (PEP 562) that resolves its names on first
    access: a name of ``module_of`` from its submodule, a submodule of ``modules`` itself
    (``package.run`` before anything imported it). Importing one light submodule of such a
    package (mpfc_drake.sweep.forkserver, mpfc_drake.plots.processes) then does not import
    what its other modules need (pydrake, Dask, matplotlib)."""

    def __getattr__(name: str) -> Any:
        if name in module_of:
            return getattr(importlib.import_module(f"{package}.{module_of[name]}"), name)
        if name in modules:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
