"""The suite's tests check what they claim: none asserts only that a file exists, has some
size or starts with some magic bytes (such a test passes for any figure or any output)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

TESTS = Path(__file__).resolve().parent

#: An assertion about a file's presence or bytes only, not about what it holds.
FILE_ONLY = re.compile(r"\.exists\(\)|\.is_file\(\)|\.st_size|read_bytes\(\)\s*\[|"
                       r"startswith\(\s*(?:b['\"]|PNG_MAGIC)|PNG_MAGIC|len\(data\)")


def _checks(function: ast.FunctionDef, helpers: dict[str, ast.FunctionDef]) -> list[str]:
    """The source of the function's checks: assert statements, calls of checkers (pytest's,
    numpy's, and ``check_*`` / ``assert_*`` helpers imported from elsewhere), and the checks
    of the module's own helpers it calls, followed into them."""
    checks: list[str] = []
    for node in ast.walk(function):
        if isinstance(node, ast.Assert):
            checks.append(ast.unparse(node))
        elif isinstance(node, ast.Call):
            name = ast.unparse(node.func)
            if name in helpers and helpers[name] is not function:
                checks += _checks(helpers[name], {k: v for k, v in helpers.items()
                                                  if k != name})
            elif re.search(r"(?:^|\.)_?(?:assert\w*|check_\w+|raises|warns|approx)$", name):
                checks.append(ast.unparse(node))
    return checks


def weak_tests(source: str) -> list[str]:
    """Names of the test functions in ``source`` whose every check is about a file only,
    or that check nothing."""
    tree = ast.parse(source)
    helpers = {f.name: f for f in tree.body
               if isinstance(f, ast.FunctionDef) and not f.name.startswith("test_")}
    weak = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
            checks = _checks(node, helpers)
            if not checks or all(FILE_ONLY.search(c) for c in checks):
                weak.append(node.name)
    return weak


def test_the_scan_finds_file_only_tests():
    source = '''
def test_png_only(tmp_path):
    data = out.read_bytes()
    assert data[:8] == b"\\x89PNG\\r\\n\\x1a\\n" and len(data) > 20_000

def test_file_size_only(tmp_path):
    assert (tmp_path / "a.png").stat().st_size > 1000

def test_nothing():
    plot_run(log)

def test_lines(tmp_path):
    assert out.exists()
    np.testing.assert_array_equal(line.get_ydata(), log["u"][:, 0])

def _is_png(path):
    assert path.read_bytes()[:8] == PNG_MAGIC

def test_through_a_file_only_helper(tmp_path):
    _is_png(plot_run(log))

def _same_lines(fig, log):
    assert fig.axes[0].lines[0].get_ydata() == log["u"]

def test_through_a_helper_that_looks(tmp_path):
    _same_lines(plot_run(log), log)
'''
    assert weak_tests(source) == ["test_png_only", "test_file_size_only", "test_nothing",
                                  "test_through_a_file_only_helper"]


def test_no_test_checks_only_a_file():
    weak = {path.relative_to(TESTS).as_posix(): weak_tests(path.read_text())
            for path in sorted(TESTS.rglob("test_*.py"))}
    assert len(weak) > 40
    assert not {name: tests for name, tests in weak.items() if tests}
