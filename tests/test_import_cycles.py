"""No module of the project imports another that imports it back, directly or through others.

Checked on the import graph that grimp builds (the library under import-linter), apart from the
contracts of pyproject.toml: every import counts, those inside functions and under
``TYPE_CHECKING`` too.
"""

from __future__ import annotations

from pathlib import Path

import grimp
import pytest

PACKAGES = ("cdpr", "cdpr_cli", "service", "workers")

# The cycles the project has today, each with why it stands. An entry that no longer matches a
# cycle of the graph fails the test as well: remove it.
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def import_cycles(graph: grimp.ImportGraph) -> set[frozenset[str]]:
    """The graph's cycles: each set of two or more modules that all import one another,
    directly or through others (a strongly connected component)."""
    cycles: set[frozenset[str]] = set()
    placed: set[str] = set()
    for module in sorted(graph.modules):
        if module in placed:
            continue
        # Imported by ``module`` and importing it, directly or not.
        around = graph.find_upstream_modules(module) & graph.find_downstream_modules(module)
        if around:
            cycle = frozenset({module, *around})
            placed |= cycle
            cycles.add(cycle)
    return cycles


def describe(graph: grimp.ImportGraph, cycle: frozenset[str]) -> str:
    """One way round ``cycle``: ``a -> b -> a``."""
    first = min(cycle)
    other = next(module for module in sorted(cycle) if module != first)
    there = graph.find_shortest_chain(importer=first, imported=other) or (first, other)
    back = graph.find_shortest_chain(importer=other, imported=first) or (other, first)
    return " -> ".join((*there, *back[1:]))


def project_graph() -> grimp.ImportGraph:
    return grimp.build_graph(*PACKAGES, cache_dir=None)


def test_no_module_imports_itself_back() -> None:
    graph = project_graph()
    cycles = import_cycles(graph)
    new = [describe(graph, cycle) for cycle in sorted(cycles - KNOWN_CYCLES.keys(), key=min)]
    stale = [sorted(cycle) for cycle in KNOWN_CYCLES.keys() - cycles]
    assert not new, "modules that import themselves back:\n" + "\n".join(new)
    assert not stale, f"KNOWN_CYCLES lists cycles the graph no longer has: {stale}"


def _package(root: Path, name: str, modules: dict[str, str]) -> None:
    package = root / name
    package.mkdir()
    (package / "__init__.py").write_text("")
    for module, source in modules.items():
        (package / f"{module}.py").write_text(source)


def test_the_check_finds_a_planted_cycle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a -> b -> c -> a, the last one inside a function; d imports a, and nothing imports d.
    _package(
        tmp_path,
        "planted_cycle",
        {
            "a": "from planted_cycle import b\n",
            "b": "import planted_cycle.c\n",
            "c": "def later():\n    from planted_cycle.a import later\n",
            "d": "import planted_cycle.a\n",
        },
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    graph = grimp.build_graph("planted_cycle", cache_dir=None)
    cycles = import_cycles(graph)
    assert cycles == {frozenset({"planted_cycle.a", "planted_cycle.b", "planted_cycle.c"})}
    assert describe(graph, next(iter(cycles))) == (
        "planted_cycle.a -> planted_cycle.b -> planted_cycle.c -> planted_cycle.a"
    )


def test_the_check_passes_a_package_without_cycles(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _package(
        tmp_path,
        "planted_layers",
        {"a": "import planted_layers.b\n", "b": "import planted_layers.c\n", "c": ""},
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert import_cycles(grimp.build_graph("planted_layers", cache_dir=None)) == set()
