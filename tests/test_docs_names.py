"""Every code name that docs/method.md maps an equation to (and docs/testing.md, docs/api.md cite) exists.

docs/method.md names functions relative to the ``vmcdp_cli`` package (``planning.common.lookahead``);
a name that no longer resolves after a move or a rename would send a reader to nothing. A token counts as
a code name when it is backticked, dotted, and its first component is a module or subpackage of
``vmcdp_cli`` (so config fields such as ``adaptation.enabled`` and file names are not read as code).
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import vmcdp_cli

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "docs" / "method.md", ROOT / "docs" / "testing.md", ROOT / "docs" / "api.md"]
TOKEN = re.compile(r"`((?:vmcdp_cli\.)?[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)(?:\(\))?`")
TOP_LEVEL = {m.name for m in pkgutil.iter_modules(vmcdp_cli.__path__)}
#: The second component of these is a module of the package, never a config field of the same name.
PACKAGES = {m.name for m in pkgutil.iter_modules(vmcdp_cli.__path__) if m.ispkg}


def resolve(dotted: str):
    """The object ``vmcdp_cli.<dotted>`` names, or raise LookupError."""
    parts = dotted.removeprefix("vmcdp_cli.").split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module("vmcdp_cli." + ".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                raise LookupError(f"{dotted}: {'.'.join(parts[:i])} has no {'.'.join(parts[i:])}")
            obj = getattr(obj, attr)
        return obj
    raise LookupError(f"{dotted}: no such module")


def code_names(text: str) -> list[str]:
    names = []
    for match in TOKEN.finditer(text):
        dotted = match.group(1).removeprefix("vmcdp_cli.")
        first, _, rest = dotted.partition(".")
        if first not in PACKAGES or rest.split(".")[-1] in ("py", "md", "yaml", "csv", "json", "c", "h"):
            continue  # a module-level file (errors, methods) or a config key is not mapped here
        names.append(dotted)
    return names


def test_the_reader_finds_names_and_skips_config_fields():
    text = "`planning.common.lookahead` and `adaptation.enabled` and `model/grid.py` and `spec.build.yaml`"
    assert code_names(text) == ["planning.common.lookahead"]


def test_a_missing_name_is_reported():
    with pytest.raises(LookupError, match="has no no_such_function"):
        resolve("planning.common.no_such_function")


@pytest.mark.parametrize("doc", [d for d in DOCS if d.exists()], ids=lambda d: d.name)
def test_every_code_name_in_the_docs_resolves(doc):
    missing = []
    for name in sorted(set(code_names(doc.read_text(encoding="utf-8")))):
        try:
            resolve(name)
        except LookupError as exc:
            missing.append(str(exc))
    assert missing == []
