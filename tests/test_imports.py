"""No import circles among the project's modules (gym_suspension, baselines, training).

Every ``import`` and ``from ... import`` of a module, at its top or inside a function
(a deferred import still ties the two modules together), read with ``ast``: an edge to the
most specific project module it names. The graph's strongly connected components of more
than one module are the circles.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gym_suspension", "baselines", "training")


def project_modules() -> dict[str, Path]:
    """Dotted module name -> source file of every .py module of :data:`PACKAGES`."""
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _is_extension(modules: dict[str, Path], package: str, name: str) -> bool:
    """Whether ``package.name`` is a compiled extension module beside the package's .py."""
    init = modules.get(package)
    if init is None or init.name != "__init__.py":
        return False
    return any(p.suffix in (".so", ".pyd") for p in init.parent.glob(f"{name}.*"))


def _owner(modules: dict[str, Path], dotted: str) -> str | None:
    """The most specific project module of the dotted name (None outside the project)."""
    while dotted and dotted not in modules:
        dotted = dotted.rpartition(".")[0]
    return dotted or None


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules ``module`` imports."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    targets: set[str | None] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets.update(_owner(modules, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            source = ".".join([*base, node.module] if node.level else [node.module or ""])
            source = source.strip(".")
            for alias in node.names:
                submodule = f"{source}.{alias.name}"
                if submodule in modules:
                    targets.add(submodule)
                elif not _is_extension(modules, source, alias.name):
                    targets.add(_owner(modules, source))
    return {t for t in targets if t is not None and t != module}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            child = next(edges, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def import_graph() -> dict[str, set[str]]:
    modules = project_modules()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def test_the_project_has_no_import_circles() -> None:
    graph = import_graph()
    found = circles(graph)
    described = [
        " <-> ".join(c) + ": " + "; ".join(f"{m} -> {sorted(graph[m] & set(c))}" for m in c)
        for c in found
    ]
    assert not found, "import circles:\n" + "\n".join(described)


def test_the_circle_finder_finds_circles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert circles(graph) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_graph_reads_deferred_and_relative_imports() -> None:
    graph = import_graph()
    # The command line imports the figures inside a function.
    assert "baselines.evaluation.figures" in graph["baselines.evaluation.cli"]
    assert "baselines.evaluation.common" in graph["training.run.agents"]
    # A compiled extension is a module of its own, not its package.
    assert "gym_suspension" not in graph["gym_suspension.physics.kernel"]
