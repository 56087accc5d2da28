"""YAML reading with ``yaml.safe_load`` semantics plus two guards: duplicate keys and nesting depth.

:class:`StrictSafeLoader` is a :class:`yaml.SafeLoader` (so no tag can build a
Python object and nothing is evaluated) that additionally

* refuses a mapping that names the same key twice (plain ``safe_load`` keeps the
  last one silently), naming the key and its line;
* refuses documents nested deeper than :data:`MAX_DEPTH` (``[[[[...]]]]`` would
  otherwise end in a ``RecursionError``).
"""

from __future__ import annotations

from typing import Any

import yaml

#: Deepest nesting of sequences and mappings accepted in any YAML text vmcdp reads.
MAX_DEPTH = 64


class StrictSafeLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys and nesting deeper than :data:`MAX_DEPTH`."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nesting deeper than {MAX_DEPTH} levels", self.peek_event().start_mark
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: set = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key; the base class reports it
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark, f"duplicate key {key!r}", key_node.start_mark
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


StrictSafeLoader.add_constructor("tag:yaml.org,2002:map", StrictSafeLoader.construct_yaml_map)


def load_yaml_text(text: str, loader: type[StrictSafeLoader] = StrictSafeLoader) -> Any:
    """Parse YAML text like ``yaml.safe_load`` but with the guards of :class:`StrictSafeLoader`.

    ``loader`` may be a subclass (the numeric loader of :mod:`vmcdp_cli.spec.yamlnum`), which keeps the guards.

    Raises
    ------
    yaml.YAMLError
        Syntax errors, duplicate keys and too-deep nesting (with ``problem`` and ``problem_mark``).
    """
    try:
        return yaml.load(text, Loader=loader)  # noqa: S506 - a SafeLoader subclass
    except RecursionError:  # deep nesting inside a single scalar-free flow collection
        raise yaml.YAMLError(f"nesting deeper than {MAX_DEPTH} levels") from None


def describe_yaml_error(exc: yaml.YAMLError) -> str:
    """``"YAML syntax error at line L, column C: problem"`` for any YAMLError."""
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(exc, "problem", None) or str(exc)
    kind = "YAML error" if "duplicate key" in problem or "nesting" in problem else "YAML syntax error"
    return f"{kind}{where}: {problem}"
