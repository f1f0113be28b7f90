"""Every ```python block of README.md runs as it is, from a folder outside the repository,
with its scenario (circle_force) and with the seven-joint lwr7_table_binormal and lwr7_helix
in its place."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from mpfc_drake import REPO_ROOT

#: The README's scenario, and those its blocks run with unchanged otherwise.
SCENARIOS = ("circle_force", "lwr7_table_binormal", "lwr7_helix")
BLOCKS = re.findall(r"^```python\n(.*?)^```", (REPO_ROOT / "README.md").read_text(),
                    flags=re.S | re.M)


def test_the_readme_has_its_script_blocks():
    assert len(BLOCKS) >= 2
    assert all(f'load_scenario("{SCENARIOS[0]}"' in block for block in BLOCKS)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index: int, scenario: str, tmp_path: Path):
    script = tmp_path / f"block_{index}.py"
    script.write_text(BLOCKS[index].replace(f'load_scenario("{SCENARIOS[0]}"',
                                            f'load_scenario("{scenario}"'))
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.strip(), "a README block should print what it shows"
