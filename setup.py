"""Package data: models/ and diagrams/ (top level in the source tree) ship inside the wheel.

``pip install .`` copies them to ``mpfc_drake/_data/`` (mpfc_drake/__init__.py looks there
first); an editable install reads them in place. Everything else is in pyproject.toml.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
DATA_DIRS = ("models", "diagrams")
DATA_SUFFIXES = {".urdf", ".yaml", ".png", ".svg", ".dot", ".md"}


class BuildPyWithData(build_py):
    """build_py, then models/ and diagrams/ into <build>/mpfc_drake/_data/."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the source tree
        for name in DATA_DIRS:
            for src in sorted((ROOT / name).rglob("*")):
                if src.is_file() and src.suffix in DATA_SUFFIXES:
                    dst = Path(self.build_lib) / "mpfc_drake" / "_data" / src.relative_to(ROOT)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    self.copy_file(str(src), str(dst))


setup(cmdclass={"build_py": BuildPyWithData})
