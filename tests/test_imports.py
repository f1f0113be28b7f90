"""Dependencies run one way, bottom to top: the arm model (mpfc_drake.arm), the optimal
control problem (mpfc_drake.ocp), its solvers (mpfc_drake.solvers), the Drake blocks
(mpfc_drake.systems), the station, the diagram and a run, the studies and the CLI. No module
imports a layer above its own (the re-exporting modules at the former paths of moved code
excepted), and no module of the package imports itself back through others. The graph is
read from the source (ast), every import counted, also the ones inside functions."""

import ast
import importlib
from pathlib import Path

import pytest

import mpfc_drake

PACKAGE = Path(mpfc_drake.__file__).parent
#: The studies and figures: runs of the whole diagram, their tables and plots.
STUDIES = ("sweep", "campaign", "compare", "identify", "adaptive_study", "report", "plots")
ABOVE_SYSTEMS = ("station", "assembly", "diagram", "runner", "simulate", "stack", *STUDIES, "cli")
#: layer -> the packages and modules it never imports (names under mpfc_drake).
FORBIDDEN = {
    "arm": ("ocp", "solvers", "lwr7", "systems", *ABOVE_SYSTEMS),
    "ocp": ("solvers", "lwr7", "systems", *ABOVE_SYSTEMS),
    "solvers": ("lwr7", "systems", *ABOVE_SYSTEMS),
    "systems": ABOVE_SYSTEMS,
}
#: The solver modules (solvers/), none of them left in the problem's package (ocp/).
SOLVER_MODULES = ("rti", "nlp", "condensing", "riccati", "qp", "daqp_c", "daqp_factor",
                  "preparation")
#: Former paths of moved code: module -> (its new home, the names it re-exports).
ALIASES = {
    "mpfc_drake.robot": ("mpfc_drake.arm.friction", ("JointFriction",)),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, name: str, modules: set[str]) -> set[str]:
    """The package's modules that ``path`` imports (relative imports resolved); ``from pkg
    import sub`` of a submodule counts as importing pkg.sub (not pkg's __init__)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for a in node.names:
                found.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
    return {m for m in found if m in modules and m != name}


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    return {name: _imports(path, name, set(files)) for name, path in files.items()}


def _in(module: str, names: tuple[str, ...]) -> bool:
    """Whether ``module`` is one of mpfc_drake.<name> or inside such a package."""
    return any(module == f"mpfc_drake.{n}" or module.startswith(f"mpfc_drake.{n}.")
               for n in names)


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_no_layer_imports_a_layer_above_it(layer):
    graph = _graph()
    modules = [m for m in graph if _in(m, (layer,)) and m not in ALIASES]
    assert len(modules) >= 3, modules  # the layer is there and read
    bad = {m: sorted(d for d in graph[m] if _in(d, FORBIDDEN[layer])) for m in modules}
    assert not any(bad.values()), {m: d for m, d in bad.items() if d}


def test_the_rules_see_an_upward_edge():
    """The check itself: an edge into a forbidden layer is found (the assembly imports the
    OCP, so the OCP may not import it)."""
    graph = _graph()
    assert "mpfc_drake.ocp.problem" in graph["mpfc_drake.assembly"]
    assert _in("mpfc_drake.assembly", FORBIDDEN["ocp"])
    assert _in("mpfc_drake.sweep.api", FORBIDDEN["systems"])
    assert not _in("mpfc_drake.simulated", ("simulate",))


def test_the_arm_model_imports_nothing_else_of_the_package():
    graph = _graph()
    arm = [m for m in graph if _in(m, ("arm",))]
    assert "mpfc_drake.arm.dynamics" in arm and "mpfc_drake.arm.friction" in arm
    bad = {m: sorted(d for d in graph[m] if not _in(d, ("arm",))) for m in arm}
    assert not any(bad.values()), {m: d for m, d in bad.items() if d}


def test_every_solver_module_is_in_the_solver_layer():
    graph = _graph()
    for name in SOLVER_MODULES:
        assert f"mpfc_drake.solvers.{name}" in graph and f"mpfc_drake.ocp.{name}" not in graph


@pytest.mark.parametrize("old", sorted(ALIASES))
def test_former_paths_re_export_the_moved_code(old):
    new, names = ALIASES[old]
    old_module, new_module = importlib.import_module(old), importlib.import_module(new)
    for name in names:
        assert getattr(old_module, name) is getattr(new_module, name), name


def test_no_import_cycle_in_the_package():
    graph = _graph()
    assert "mpfc_drake.ocp.model" in graph["mpfc_drake.ocp.problem"]  # the graph is read
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(path[path.index(d):] + [d])
            elif d not in state:
                visit(d, [*path, d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


def test_light_submodules_import_no_heavy_dependency():
    """The packages whose names resolve on first access (mpfc_drake.lazy_getattr): their
    light submodules import neither pydrake, Dask nor matplotlib; the names still resolve."""
    import subprocess
    import sys

    code = ("import sys, mpfc_drake.sweep.forkserver, mpfc_drake.plots.processes\n"
            "print(sorted(m for m in ('pydrake', 'dask', 'matplotlib') if m in sys.modules))\n"
            "import mpfc_drake.plots as p, mpfc_drake.sweep as s\n"
            "print(p.plot_run.__module__, s.run_sweep.__module__, s.plan.__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out == ["[]", "mpfc_drake.plots.run mpfc_drake.sweep.api mpfc_drake.sweep.plan"]
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        importlib.import_module("mpfc_drake.plots").nothing  # noqa: B018
