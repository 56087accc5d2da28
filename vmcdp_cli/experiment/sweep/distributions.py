"""The Monte Carlo distribution syntax of ``vmcdp sweep --random``, parsed without evaluation.

A distribution is written as a call with numeric arguments::

    uniform(lo, hi)
    loguniform(lo, hi)                       # log-uniform, 0 < lo < hi
    normal(mu, sigma)
    normal(mu, sigma, lower=a, upper=b)      # truncated to [a, b]

Every argument may be a number or a list of numbers (one per element of a
list-valued field); arguments may also be given by name (``lo=0.5``). The
optional ``scale=path.to.field`` multiplies each draw by that config field
(a number or a list), so ``uniform(0.5, 1.5, scale=adaptation.true_values)``
draws each entry between half and one and a half times its true value. The
path is looked up from the top of the config first, then beside the swept key
(``scale=true_values`` next to ``adaptation.initial_estimate``).

Draws are elementwise: their shape is the broadcast shape of the arguments and
of the scale field; when all of them are scalars and the swept field holds a
list, one value is drawn per entry of that list.

The text is split into a name and arguments with a regular expression and each
argument is read with :func:`vmcdp_cli.spec.yamlnum.load_yaml_value` (YAML, safe
loader); nothing is evaluated.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.yamlnum import load_yaml_value

#: Positional parameter names of each distribution, then the keyword-only ones.
_PARAMS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "uniform": (("lo", "hi"), ()),
    "loguniform": (("lo", "hi"), ()),
    "normal": (("mu", "sigma"), ("lower", "upper")),
}
_CALL = re.compile(r"^\s*([A-Za-z_]+)\s*\((.*)\)\s*$", re.DOTALL)
_FIELD_PATH = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class Distribution:
    """One parsed distribution.

    Attributes
    ----------
    kind : str
        ``uniform``, ``loguniform`` or ``normal``.
    params : dict of str to ndarray
        Numeric parameters, each a scalar or a 1-D array, shape ``()`` or ``(L,)``.
    scale : str or None
        Dotted config path of the field each draw is multiplied by.
    text : str
        The text it was parsed from (for manifests and messages).
    """

    kind: str
    params: dict[str, np.ndarray] = field(default_factory=dict)
    scale: str | None = None
    text: str = ""

    def shape(self, scale_value: np.ndarray | None, field_value) -> tuple[int, ...]:
        """Shape of one draw, given the scale field's value and the swept field's current value."""
        shapes = [np.shape(v) for v in self.params.values()]
        if scale_value is not None:
            shapes.append(np.shape(scale_value))
        try:
            shape = np.broadcast_shapes(*shapes)
        except ValueError:
            raise ValueError(f"{self.text}: arguments and scale have incompatible lengths {shapes}") from None
        if shape == () and isinstance(field_value, list):
            shape = (len(field_value),)
        return shape

    def draw(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Unscaled draws of ``shape`` (the scale is applied by the caller, per cell)."""
        p = {k: np.broadcast_to(v, shape) for k, v in self.params.items()}
        if self.kind == "uniform":
            return rng.uniform(p["lo"], p["hi"], size=shape)
        if self.kind == "loguniform":
            return np.exp(rng.uniform(np.log(p["lo"]), np.log(p["hi"]), size=shape))
        mu, sigma = p["mu"], p["sigma"]
        lower = p.get("lower", np.full(shape, -np.inf))
        upper = p.get("upper", np.full(shape, np.inf))
        a, b = (lower - mu) / sigma, (upper - mu) / sigma
        return np.asarray(stats.truncnorm.rvs(a, b, loc=mu, scale=sigma, size=shape, random_state=rng), dtype=float)


def _split_arguments(text: str) -> list[str]:
    """Split at commas outside brackets."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    tail = text[start:]
    if tail.strip() or parts:
        parts.append(tail)
    return [p.strip() for p in parts]


def _number_or_list(name: str, raw: str) -> np.ndarray:
    value = load_yaml_value(raw)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(value, list) and value:
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok:
        raise ValueError(f"argument {name} = {raw!r} is not a number or a list of numbers")
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"argument {name} = {raw!r} must be finite")
    return arr


def parse_distribution(text: str) -> Distribution:
    """Parse ``name(arg, ..., key=value)``.

    Raises
    ------
    ValueError
        With a message saying what is wrong; callers turn it into a :class:`ConfigError`
        that names the option or field.
    """
    match = _CALL.match(text)
    if not match:
        raise ValueError(f"{text!r} is not of the form name(arguments), e.g. uniform(0.5, 1.5)")
    kind, body = match.group(1), match.group(2)
    if kind not in _PARAMS:
        raise ValueError(f"unknown distribution {kind!r}; choose from {', '.join(_PARAMS)}")
    positional, keyword_only = _PARAMS[kind]
    allowed = positional + keyword_only + ("scale",)
    params: dict[str, np.ndarray] = {}
    scale = None
    seen_keyword = False
    args = _split_arguments(body)
    for index, arg in enumerate(args):
        if not arg:
            raise ValueError(f"{text!r}: empty argument")
        key_match = re.match(r"^([A-Za-z_]+)\s*=(.*)$", arg, re.DOTALL)
        if key_match:
            name, raw = key_match.group(1), key_match.group(2).strip()
            seen_keyword = True
        else:
            if seen_keyword:
                raise ValueError(f"{text!r}: positional argument after a named one")
            if index >= len(positional):
                raise ValueError(f"{kind} takes {len(positional)} positional arguments ({', '.join(positional)})")
            name, raw = positional[index], arg
        if name not in allowed:
            raise ValueError(f"{kind} has no argument {name!r}; it takes {', '.join(allowed)}")
        if name in params or (name == "scale" and scale is not None):
            raise ValueError(f"{text!r}: argument {name!r} given twice")
        if name == "scale":
            if not _FIELD_PATH.match(raw):
                raise ValueError(f"scale={raw!r} must name a config field, e.g. scale=adaptation.true_values")
            scale = raw
        else:
            params[name] = _number_or_list(name, raw)
    missing = [p for p in positional if p not in params]
    if missing:
        raise ValueError(f"{kind} needs {', '.join(positional)}; missing {', '.join(missing)}")
    _check(kind, params, text)
    return Distribution(kind, params, scale, text.strip())


def _check(kind: str, params: dict[str, np.ndarray], text: str) -> None:
    try:
        np.broadcast_shapes(*(np.shape(v) for v in params.values()))
    except ValueError:
        raise ValueError(f"{text!r}: list arguments have different lengths") from None
    if any(np.ndim(v) > 1 for v in params.values()):
        raise ValueError(f"{text!r}: arguments must be numbers or flat lists")
    if kind in ("uniform", "loguniform") and np.any(params["lo"] >= params["hi"]):
        raise ValueError(f"{text!r}: needs lo < hi")
    if kind == "loguniform" and np.any(params["lo"] <= 0):
        raise ValueError(f"{text!r}: loguniform needs 0 < lo")
    if kind == "normal":
        if np.any(params["sigma"] <= 0):
            raise ValueError(f"{text!r}: needs sigma > 0")
        lo = params.get("lower", -np.inf)
        hi = params.get("upper", np.inf)
        if np.any(np.asarray(lo) >= np.asarray(hi)):
            raise ValueError(f"{text!r}: needs lower < upper")


def parse_random_option(item: str, where: str = "--random") -> tuple[str, Distribution]:
    """Parse ``path.to.field=DIST`` (the ``--random`` option); errors name ``where``."""
    if "=" not in item:
        raise ConfigError.single(where, f"{item!r} is not of the form path.to.field=distribution(...)")
    key, text = item.split("=", 1)
    key = key.strip()
    if not _FIELD_PATH.match(key):
        raise ConfigError.single(where, f"{key!r} is not a dotted field path")
    try:
        return key, parse_distribution(text)
    except ValueError as exc:
        raise ConfigError.single(where, f"{key}: {exc}") from None
