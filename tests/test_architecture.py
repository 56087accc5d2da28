"""The package's imports obey the layers that docs/architecture.md declares, and form no cycle.

A property test of the source itself: every ``import`` in ``vmcdp_cli`` (module level and deferred
inside functions, read with :mod:`ast`) is resolved to the package module it names, then checked
against the layer table parsed from docs/architecture.md. Each rule is also shown to fail on a copy of
the package with one planted import, so a checker that accepted everything would be caught.
"""

from __future__ import annotations

import ast
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "vmcdp_cli"


def declared_layers(doc: Path = ROOT / "docs" / "architecture.md") -> list[tuple[str, tuple[str, ...]]]:
    """``[(layer, (module prefix, ...)), ...]`` top to bottom, from the table of docs/architecture.md."""
    layers = []
    for line in doc.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0] not in ("layer", "") and not set(cells[0]) <= {"-"}:
            prefixes = tuple(re.findall(r"`([\w.]+)`", cells[2]))
            if prefixes and all(p.split(".")[0] == PACKAGE for p in prefixes):
                layers.append((cells[0], prefixes))
    return layers


def module_name(path: Path, package_dir: Path) -> str:
    parts = list(path.relative_to(package_dir.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(package_dir: Path) -> dict[str, list[tuple[str, int]]]:
    """``{module: [(imported package module, line), ...]}`` for every module under ``package_dir``."""
    files = {module_name(p, package_dir): p for p in package_dir.rglob("*.py")}
    graph: dict[str, list[tuple[str, int]]] = {}
    for mod, path in files.items():
        if path.name == "template.py" and path.parent.name == "kernels":
            continue  # kernel source text, appended to generated modules, never imported as is
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        edges = []
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    targets.append(sub if sub in files else target)
            elif isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            for target in targets:
                while target and target not in files:  # `import vmcdp_cli.a.b` names module a.b
                    target = target.rpartition(".")[0]
                if target.split(".")[0] == PACKAGE and target != mod:
                    edges.append((target, node.lineno))
        graph[mod] = edges
    return graph


def layer_of(module: str, layers) -> int:
    best, rank = -1, None
    for i, (_, prefixes) in enumerate(layers):
        for prefix in prefixes:
            exact_root = prefix == PACKAGE
            hit = module == prefix if exact_root else (module == prefix or module.startswith(prefix + "."))
            if hit and len(prefix) > best:
                best, rank = len(prefix), i
    if rank is None:
        raise AssertionError(f"{module} is in no layer of docs/architecture.md")
    return rank


def upward_imports(graph, layers) -> list[str]:
    """Each import of a module in a higher layer, as ``"a (layer) line N imports b (layer)"``."""
    names = [name for name, _ in layers]
    found = []
    for mod, edges in sorted(graph.items()):
        here = layer_of(mod, layers)
        for target, line in edges:
            there = layer_of(target, layers)
            if there < here:
                found.append(f"{mod} ({names[here]}) line {line} imports {target} ({names[there]})")
    return found


def import_cycles(graph) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w, _ in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                cycles.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_the_layer_table_is_read_from_the_document():
    layers = declared_layers()
    assert [name for name, _ in layers][:2] == ["cli", "api"]
    assert layers[-1][0] == "base" and len(layers) >= 8


def test_no_module_imports_a_layer_above_its_own():
    assert upward_imports(import_graph(ROOT / PACKAGE), declared_layers()) == []


def test_no_import_cycles():
    assert import_cycles(import_graph(ROOT / PACKAGE)) == []


def test_every_module_is_in_a_declared_layer():
    layers = declared_layers()
    for mod in import_graph(ROOT / PACKAGE):
        layer_of(mod, layers)


@pytest.fixture
def package_copy(tmp_path):
    copy = tmp_path / PACKAGE
    shutil.copytree(ROOT / PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def _plant(path: Path, line: str) -> None:
    path.write_text(path.read_text(encoding="utf-8") + "\n" + line + "\n", encoding="utf-8")


def test_a_planted_upward_import_is_reported(package_copy):
    # the grid (model) reaching up into the command line
    _plant(package_copy / "model" / "grid.py", "def _planted():\n    from ..cli import app  # noqa")
    found = upward_imports(import_graph(package_copy), declared_layers())
    assert len(found) == 1 and found[0].startswith("vmcdp_cli.model.grid (model)") and "vmcdp_cli.cli" in found[0]


def test_a_planted_cycle_is_reported(package_copy):
    # model.tracking imports model.systems.base; the base importing tracking back closes a loop
    _plant(package_copy / "model" / "systems" / "base.py", "import vmcdp_cli.model.tracking  # noqa")
    cycles = import_cycles(import_graph(package_copy))
    assert any({"vmcdp_cli.model.tracking", "vmcdp_cli.model.systems.base"} <= set(c) for c in cycles)
