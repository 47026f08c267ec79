"""The import graph of the project's code (door_gym, policies, door_gym_lab, scripts, benchmarks,
experiments) has no cycle of any kind and follows the layering door_gym -> policies -> door_gym_lab
-> scripts; nothing in the library imports experiments or benchmarks.

Every ``import`` statement counts: module level, inside functions and under ``if TYPE_CHECKING:``
(a type-only import still ties the two modules together). The graph is read from the source
(``ast``), so no module is imported to build it.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("door_gym", "policies", "door_gym_lab", "scripts", "benchmarks", "experiments")
#: Top-level package -> the project's packages it must not import (the layering, bottom up).
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "door_gym": ("policies", "door_gym_lab", "scripts", "benchmarks", "experiments"),
    "policies": ("door_gym_lab", "scripts", "benchmarks", "experiments"),
    "door_gym_lab": ("scripts", "benchmarks", "experiments"),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules() -> dict[str, Path]:
    """Module name -> source file of every module of the project's packages."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            modules[_module_name(path)] = path
    return modules


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The project module ``name`` refers to: itself, or its longest prefix that is a module."""
    while name:
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def _imported_modules(tree: ast.AST, module: str, is_package: bool, modules: dict[str, Path]) -> set[str]:
    """The project modules imported anywhere in ``tree`` (module level, functions, ``if TYPE_CHECKING:``).

    ``import a.b`` and ``from a.b import c`` name ``a.b`` (or ``a.b.c`` where ``c`` is a submodule);
    a name that is no module of the project counts as its longest prefix that is one. The parent
    packages that Python runs first are not edges (every submodule import would be one)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package, one level up per extra dot
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module
            names = [f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in modules else stem for alias in node.names]
        else:
            continue
        found |= {target for target in map(lambda n: _resolve(n, modules), names) if target is not None}
    return found - {module}


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports."""
    modules = project_modules()
    return {module: _imported_modules(ast.parse(path.read_text(), filename=str(path)), module,
                                      path.name == "__init__.py", modules)
            for module, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def layering_violations(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(importer, imported) pairs that import upward (``FORBIDDEN``)."""
    bad = []
    for module, targets in sorted(graph.items()):
        forbidden = FORBIDDEN.get(module.split(".")[0], ())
        bad += [(module, t) for t in sorted(targets) if t.split(".")[0] in forbidden]
    return bad


def test_the_graph_covers_every_package():
    graph = import_graph()
    assert {m.split(".")[0] for m in graph} == set(PACKAGES)
    assert "door_gym.config" in graph["door_gym.env"]


def test_type_only_function_level_and_relative_imports_count():
    source = ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from door_gym.config import EnvConfig\n"
              "def f():\n    import door_gym.model.walls.nothing\n"
              "from .mechanisms import FAMILIES\nfrom door_gym import env\n")
    found = _imported_modules(ast.parse(source), "door_gym.model.scene", False, project_modules())
    assert found == {"door_gym.config", "door_gym.model.walls", "door_gym.model.mechanisms", "door_gym.env"}


def test_cycles_finds_every_module_of_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [["a", "b", "c"]]


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_layering_door_gym_policies_lab_scripts():
    assert layering_violations(import_graph()) == []
