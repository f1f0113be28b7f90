"""The guides in docs/: every ```python block runs as it is, the README's and the guides' links
resolve, and the product speaks of itself only (no change history in prose or code)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from mpfc_drake import REPO_ROOT

DOCS = REPO_ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))
BLOCK = re.compile(r"^```python\n(.*?)^```", flags=re.S | re.M)
BLOCKS = [(page.name, i, code) for page in PAGES
          for i, code in enumerate(BLOCK.findall(page.read_text()))]


def test_the_guides_have_script_blocks():
    assert {"scenarios.md", "scripting.md", "figures.md", "studies.md"} <= {
        name for name, _, _ in BLOCKS}


@pytest.mark.parametrize("name, index, code", BLOCKS, ids=[f"{n}-{i}" for n, i, _ in BLOCKS])
def test_docs_block_runs(name: str, index: int, code: str, tmp_path: Path):
    script = tmp_path / f"{Path(name).stem}_{index}.py"
    script.write_text(code)
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.strip(), f"{name} block {index} should print what it shows"


LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("page", [REPO_ROOT / "README.md", *PAGES], ids=lambda p: p.name)
def test_relative_links_resolve(page: Path):
    targets = [t for t in LINK.findall(page.read_text()) if "://" not in t]
    missing = [t for t in targets if not (page.parent / t).exists()]
    assert not missing, f"{page.name} links to missing files: {missing}"


# -- no history in the product -------------------------------------------------------------

#: Words that belong in commit messages, not in the product: issue numbers, sessions,
#: engineers, numbered runs of a past campaign, and short commit hashes as baselines.
HISTORY = {
    "an issue number": re.compile(r"\bissues?[ _#]*\d+", re.I),
    "the issue": re.compile(r"\b(?:the|an|this) issue(?:'s)?\b", re.I),
    "a session": re.compile(r"\bsessions?\b", re.I),
    "an engineer": re.compile(r"\bengineers?\b", re.I),
}
RECORDS = {  # allowed in benchmarks/RESULTS.md, the dated record of measurements
    "a numbered campaign run": re.compile(
        r"(?<!--)\bruns? \d+(?:,? (?:and )?\d+)*\b(?! runs)(?!\s*%)", re.I),
    "a short commit hash": re.compile(
        r"(?<![0-9A-Za-z_])(?=[0-9a-f]*[a-f])[0-9a-f]{7,12}(?![0-9A-Za-z_])"),
}


def _product_files() -> list[Path]:
    files = [REPO_ROOT / "README.md", *PAGES, *sorted((REPO_ROOT / "benchmarks").glob("*.py"))]
    for folder, pattern in (("mpfc_drake", "*.py"), ("examples", "*.py"),
                            ("diagrams", "*.yaml"), ("docs", "*.py")):
        files += sorted((REPO_ROOT / folder).rglob(pattern))
    return [f for f in files if "_build" not in f.parts]


def _hits(path: Path, patterns: dict[str, re.Pattern]) -> list[str]:
    hits = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        for what, pattern in patterns.items():
            for match in pattern.finditer(line):
                hits.append(f"{path.relative_to(REPO_ROOT)}:{number}: {what}: {match.group(0)!r}")
    return hits


def test_the_history_scan_finds_what_it_looks_for():
    lines = ["as issue 14 asked", "issue17_helix", "the issue's criteria",
             "measured in this session", "another engineer's tests", "campaign runs 112 and 149",
             "against dabfecf"]
    found = [what for line in lines for what, p in (HISTORY | RECORDS).items() if p.search(line)]
    assert found == ["an issue number", "an issue number", "the issue", "a session", "an engineer",
                     "a numbered campaign run", "a short commit hash"]
    clean = ["mpfc-drake campaign --runs 200", "200 runs", "a 40-hex citation "
             "464d48c000bb0cf79ebf2073d73e42dfb6a7b17b", "issues are refused", "1e3 N/m"]
    assert not [line for line in clean for p in (HISTORY | RECORDS).values() if p.search(line)]


def test_no_history_in_the_product():
    files = _product_files()
    assert len(files) > 50 and REPO_ROOT / "mpfc_drake" / "admittance.py" in files
    hits = [hit for f in files for hit in _hits(f, HISTORY | RECORDS)]
    hits += _hits(REPO_ROOT / "benchmarks" / "RESULTS.md", HISTORY)
    assert not hits, "\n".join(hits)
