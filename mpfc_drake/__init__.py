"""mpfc-drake: model predictive path following with force feedback on Drake."""

from pathlib import Path

__version__ = "0.1.0"

#: Repository root (models/ and diagrams/ live beside the package; install with `pip install -e .`).
REPO_ROOT = Path(__file__).resolve().parents[1]
MODELS_DIR = REPO_ROOT / "models"
DIAGRAMS_DIR = REPO_ROOT / "diagrams"
