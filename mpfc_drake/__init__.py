"""mpfc-drake: model predictive path following with force feedback on Drake."""

from pathlib import Path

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
