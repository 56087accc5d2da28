"""YAML values typed on the command line, with ``1e-3`` read as a number.

``yaml.safe_load`` follows YAML 1.1, where a float needs a dot (``1.0e-3``), so
``1e-3`` comes back as the string ``"1e-3"``. Sweep values and distribution
arguments are written that way all the time; this loader is the safe loader
plus the YAML 1.2 float pattern. Nothing is evaluated. It is the strict loader
of :mod:`vmcdp_cli.spec.safe_yaml`, so sweep values and sweep files are refused for
duplicate keys and for nesting deeper than :data:`~vmcdp_cli.spec.safe_yaml.MAX_DEPTH`
exactly as configs are.
"""

from __future__ import annotations

import re

import yaml

from vmcdp_cli.spec.safe_yaml import StrictSafeLoader, describe_yaml_error
from vmcdp_cli.spec.safe_yaml import load_yaml_text as _strict_load


class NumericSafeLoader(StrictSafeLoader):
    """:class:`~vmcdp_cli.spec.safe_yaml.StrictSafeLoader` that also reads ``1e-3``, ``2E+5`` and ``.5`` as floats."""


NumericSafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def load_yaml_value(text: str):
    """Parse one YAML value (a number, a list, a string ...) with :class:`NumericSafeLoader`.

    Raises
    ------
    ValueError
        The text is not valid YAML.
    """
    try:
        return _strict_load(text, NumericSafeLoader)
    except yaml.YAMLError as exc:
        shown = text if len(text) <= 60 else text[:57] + "..."
        raise ValueError(f"{shown!r} is not valid YAML ({describe_yaml_error(exc)})") from None


def load_yaml_text(text: str):
    """A whole YAML document (a sweep file), read with :class:`NumericSafeLoader`.

    Raises
    ------
    yaml.YAMLError
        As :func:`vmcdp_cli.spec.safe_yaml.load_yaml_text` (syntax, duplicate keys, depth).
    """
    return _strict_load(text, NumericSafeLoader)
