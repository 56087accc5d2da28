"""No module reads another object's private attribute (issue 25: ``cost._lx``, ``system._f``, ...).

A property test of the source itself, read with :mod:`ast`: an attribute ``obj._name`` (or
``getattr(obj, "_name")``, ``hasattr``, ``setattr``, ``delattr``) whose receiver is not ``self`` or
``cls`` is a private access. It is an offence when ``_name`` is private to vmcdp's own code (defined
somewhere in the package: assigned to ``self._name`` / ``cls._name``, or named in a class body or at a
module's top level) and the access is not inside a class that itself defines ``_name``: the one genuine
exception is same-class access, such as ``other._counts`` inside the class whose instances hold
``_counts``. Private names of other libraries (numba's cache internals in
:mod:`vmcdp_cli.expr.jit_cache`, ``os._exit``) are not vmcdp's classes and are out of this rule.

The checker itself is tried on small planted packages, so that one that accepted everything would fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = ROOT / "vmcdp_cli"
_ATTRIBUTE_CALLS = {"getattr", "hasattr", "setattr", "delattr"}


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _self_like(node: ast.AST) -> bool:
    return isinstance(node, ast.Name) and node.id in ("self", "cls")


def _class_names(cls: ast.ClassDef) -> set[str]:
    """Private names a class defines: its body's functions and assignments, and ``self._x`` / ``cls._x`` stores."""
    names: set[str] = set()
    for item in cls.body:
        if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(item.name)
        elif isinstance(item, ast.Assign):
            names.update(t.id for t in item.targets if isinstance(t, ast.Name))
        elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
            names.add(item.target.id)
    for node in ast.walk(cls):
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) and _self_like(node.value):
            names.add(node.attr)
    return {n for n in names if _private(n)}


def _module_names(tree: ast.Module) -> set[str]:
    """Private names a module defines at its top level."""
    names: set[str] = set()
    for item in tree.body:
        if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(item.name)
        elif isinstance(item, ast.Assign):
            names.update(t.id for t in item.targets if isinstance(t, ast.Name))
        elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
            names.add(item.target.id)
    return {n for n in names if _private(n)}


def _accesses(tree: ast.AST):
    """``(line, receiver text, name, enclosing class nodes)`` of every private access not through self/cls."""
    found = []

    def visit(node: ast.AST, classes: tuple) -> None:
        if isinstance(node, ast.ClassDef):
            classes = (*classes, node)
        if isinstance(node, ast.Attribute) and _private(node.attr) and not _self_like(node.value):
            found.append((node.lineno, ast.unparse(node.value), node.attr, classes))
        elif (
            isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _ATTRIBUTE_CALLS
            and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str)
            and _private(node.args[1].value) and not _self_like(node.args[0])
        ):  # fmt: skip
            found.append((node.lineno, ast.unparse(node.args[0]), node.args[1].value, classes))
        for child in ast.iter_child_nodes(node):
            visit(child, classes)

    visit(tree, ())
    return found


def private_reads(package_dir: Path) -> list[str]:
    """``"path:line: receiver._name"`` for every read of a private vmcdp attribute across classes."""
    trees = {p: ast.parse(p.read_text(encoding="utf-8")) for p in sorted(package_dir.rglob("*.py"))}
    defined: set[str] = set()
    for tree in trees.values():
        defined |= _module_names(tree)
        defined |= {n for node in ast.walk(tree) if isinstance(node, ast.ClassDef) for n in _class_names(node)}
    offences = []
    for path, tree in trees.items():
        for line, receiver, name, classes in _accesses(tree):
            if name not in defined or any(name in _class_names(c) for c in classes):
                continue
            offences.append(f"{path.relative_to(package_dir.parent)}:{line}: {receiver}.{name}")
    return offences


def test_no_module_reads_another_objects_private_attribute():
    offences = private_reads(PACKAGE_DIR)
    assert not offences, "private attributes read across classes (add a public accessor):\n" + "\n".join(offences)


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    for name, text in files.items():
        (pkg / name).write_text(text, encoding="utf-8")
    return pkg


HOLDER = """
class Holder:
    _shared = 0

    def __init__(self):
        self._value = 1

    def same_class(self, other):
        return other._value + other._shared

    def _helper(self):
        return 2
"""


def test_the_checker_flags_reads_from_outside_the_class(tmp_path):
    pkg = _package(tmp_path, {
        "holder.py": HOLDER,
        "user.py": (
            "def read(h):\n    return h._value\n\n"
            "def probe(h):\n    return hasattr(h, '_value') and getattr(h, '_shared')\n\n"
            "def call(h):\n    return h._helper()\n\n"
            "class Other:\n    def peek(self, h):\n        return h._value\n"
        ),
    })  # fmt: skip
    offences = private_reads(pkg)
    assert offences == [
        "pkg/user.py:2: h._value",
        "pkg/user.py:5: h._value",
        "pkg/user.py:5: h._shared",
        "pkg/user.py:8: h._helper",
        "pkg/user.py:12: h._value",
    ]


def test_the_checker_allows_same_class_access_and_other_libraries_privates(tmp_path):
    pkg = _package(tmp_path, {
        "holder.py": HOLDER,
        "user.py": "import os\n\ndef stop():\n    os._exit(1)\n\ndef method(h):\n    return h.__class__, h.value\n",
    })  # fmt: skip
    assert private_reads(pkg) == []


def test_a_module_private_read_through_the_module_is_flagged(tmp_path):
    pkg = _package(tmp_path, {"a.py": "_TABLE = {}\n", "b.py": "from pkg import a\n\nrows = a._TABLE\n"})
    assert private_reads(pkg) == ["pkg/b.py:3: a._TABLE"]
