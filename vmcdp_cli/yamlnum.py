"""YAML values typed on the command line, with ``1e-3`` read as a number.

``yaml.safe_load`` follows YAML 1.1, where a float needs a dot (``1.0e-3``), so
``1e-3`` comes back as the string ``"1e-3"``. Sweep values and distribution
arguments are written that way all the time; this loader is the safe loader
plus the YAML 1.2 float pattern. Nothing is evaluated.
"""

from __future__ import annotations

import re

import yaml


class NumericSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-3``, ``2E+5`` and ``.5`` as floats."""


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
        return yaml.load(text, Loader=NumericSafeLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise ValueError(f"{text!r} is not valid YAML ({getattr(exc, 'problem', exc)})") from None


def load_yaml_text(text: str):
    """A whole YAML document (a sweep file), read with :class:`NumericSafeLoader`."""
    return yaml.load(text, Loader=NumericSafeLoader)  # noqa: S506 - a SafeLoader subclass
