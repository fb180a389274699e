"""The import graph of the package against its intended layers (docs/ARCHITECTURE.md).

Every import of a ``tetherswarm`` module, at module level or inside a function, must go to
the same package or to a lower layer; the leaves (cli, plotting, adapters, export) may be
imported only lazily, inside functions. The graph of modules, without imports for type
checking only, has no cycle. Checked by parsing the sources, so a new upward import fails.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Lowest first. Packages of one layer must not import each other.
LAYERS: tuple[frozenset[str], ...] = tuple(
    frozenset(s.split())
    for s in (
        "<root> errors registry",
        "geometry",
        "world",
        "models",
        "interface datasets",
        "planning estimation",
        "control",
        "simulation",
        "experiments",
        "cli plotting adapters export",
        "__main__",
    )
)
LEAVES = LAYERS[-2]
RANK = {package: rank for rank, layer in enumerate(LAYERS) for package in layer}


def _modules() -> dict[str, Path]:
    out = {}
    for path in (SRC / "tetherswarm").rglob("*.py"):
        parts = path.relative_to(SRC).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def package(module: str) -> str:
    """``tetherswarm.estimation.joint`` -> ``estimation``; the package root -> ``<root>``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "<root>"


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _type_checking_block(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def imports(module: str) -> list[tuple[str, bool, bool]]:
    """``(imported module, at module level, for type checking only)`` of ``module``."""
    tree = ast.parse(MODULES[module].read_text())
    out: list[tuple[str, bool, bool]] = []

    def visit(node: ast.AST, top: bool, typing_only: bool) -> None:
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            if name.split(".")[0] == "tetherswarm":
                target = _resolve(name)
                if target is not None and target != module:
                    out.append((target, top, typing_only))
        lazy = isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        for child in ast.iter_child_nodes(node):
            visit(child, top and not lazy, typing_only or _type_checking_block(node))

    visit(tree, True, False)
    return out


GRAPH = {m: imports(m) for m in MODULES}


def test_every_package_has_a_layer() -> None:
    assert {package(m) for m in MODULES} <= set(RANK)


def test_no_import_goes_up_or_sideways() -> None:
    bad = []
    for module, edges in GRAPH.items():
        src = package(module)
        for target, top, _ in edges:
            dst = package(target)
            if dst == src or dst == "<root>":
                continue
            if RANK[dst] < RANK[src]:
                continue
            if dst in LEAVES and not top:
                continue  # a leaf loaded lazily, by name (a backend, a plot)
            bad.append(f"{module} -> {target}")
    assert bad == []


def test_leaves_are_imported_only_inside_functions() -> None:
    bad = [
        f"{module} -> {target}"
        for module, edges in GRAPH.items()
        for target, top, typing_only in edges
        if top and not typing_only and package(target) in LEAVES
        and package(target) != package(module) and package(module) != "__main__"
    ]
    assert bad == []


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(v: str) -> list[str] | None:
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return [*stack[stack.index(w):], w]
            if w not in state and (found := dfs(w)):
                return found
        stack.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (found := dfs(v)):
            return found
    return None


def test_no_cycle_between_modules() -> None:
    graph = {
        m: {t for t, _, typing_only in edges if not typing_only and t != "tetherswarm"}
        for m, edges in GRAPH.items()
    }
    assert _cycle(graph) is None


@pytest.mark.parametrize(
    ("graph", "expected"),
    [
        ({"a": {"b"}, "b": {"c"}, "c": set()}, None),
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
    ],
)
def test_the_cycle_finder_finds_cycles(
    graph: dict[str, set[str]], expected: list[str] | None
) -> None:
    assert _cycle(graph) == expected


def test_the_checker_sees_lazy_and_type_checking_imports() -> None:
    # single_run imports the scenario package for type checking only; the registry of
    # backends is the only way the adapters are reached.
    edges = {(t, top, tc) for t, top, tc in GRAPH["tetherswarm.experiments.single_run"]}
    assert any(package(t) == "experiments" and tc for t, _, tc in edges)
    assert ("tetherswarm.registry", True, False) in edges
    assert not any(package(t) == "adapters" for t, _, _ in edges)
