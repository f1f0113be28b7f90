"""Dependencies run one way (issue 13): the OCP (mpfc_drake.ocp) imports none of the Drake
blocks, the diagram, the simulation, the sweep or the CLI, and no module of the package
imports itself back through others. The graph is read from the source (ast), every import
counted, also the ones inside functions."""

import ast
from pathlib import Path

import mpfc_drake

PACKAGE = Path(mpfc_drake.__file__).parent
FORBIDDEN_FOR_OCP = ("mpfc_drake.systems", "mpfc_drake.diagram", "mpfc_drake.simulate",
                     "mpfc_drake.sweep", "mpfc_drake.cli")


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


def test_the_ocp_imports_no_block_diagram_simulation_sweep_or_cli():
    graph = _graph()
    ocp = [m for m in graph if m.startswith("mpfc_drake.ocp")]
    assert "mpfc_drake.ocp.problem" in ocp and "mpfc_drake.ocp.model" in ocp
    bad = {m: sorted(d for d in graph[m] if d.startswith(FORBIDDEN_FOR_OCP)) for m in ocp}
    assert not any(bad.values()), {m: d for m, d in bad.items() if d}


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
