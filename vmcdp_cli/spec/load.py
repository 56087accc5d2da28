"""Loading a YAML problem spec: reading, ``--set`` overrides, validation with field paths, and the one path
from a file to a scenario.

Configs are read with ``yaml.safe_load`` only; nothing from a config is ever evaluated or executed.
Every problem found is reported as ``path.to.field: message`` through
:class:`~vmcdp_cli.errors.ConfigError`. :func:`check_and_build` (and :func:`load_scenario` on a file)
constructs the system once and hands that one object to the cross-field checks and to the scenario.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import yaml
from pydantic import ValidationError

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.build import Scenario, build_scenario, build_system
from vmcdp_cli.spec.checks import check_consistency, check_with_system, system_section_problems
from vmcdp_cli.spec.inputs import read_yaml_file
from vmcdp_cli.spec.safe_yaml import describe_yaml_error, load_yaml_text
from vmcdp_cli.spec.schema import MAX_CONFIG_BYTES, ConfigSpec

_UNION_TAGS = {"uav_rates", "skid_steer", "linear", "expression", "quadratic", "minimum_time", "model", "gymnasium"}
#: Labels pydantic puts in an error location for the member of a plain union (``float``, ``list[float]``, ...).
_MEMBER_LABEL = re.compile(r"^(int|float|str|bool|none|list\[.*\]|dict\[.*\]|tuple\[.*\]|[A-Z]\w*Spec)$")
_READABLE = {"int": "an integer", "float": "a number", "str": "a string", "bool": "true or false"}


def _readable_type(label: str) -> str:
    """``list[list[float]]`` -> ``a list of lists of numbers``."""
    if label in _READABLE:
        return _READABLE[label]
    m = re.fullmatch(r"list\[(.*)\]", label)
    if m:
        inner = _readable_type(m.group(1))
        inner = re.sub(r"^an? ", "", inner)
        plural = re.sub(r"^(list|integer|number|string)", r"\1s", inner)
        return f"a list of {plural}"
    return label


def _format_loc(loc: tuple) -> str:
    """Dotted field path of a pydantic error location, without tagged-union tags or union member labels."""
    parts = []
    for i, item in enumerate(loc):
        if i == 1 and item in _UNION_TAGS:
            continue
        if isinstance(item, str) and _MEMBER_LABEL.match(item):
            break
        parts.append(str(item))
    return ".".join(parts)


def _union_member(loc: tuple) -> str | None:
    for item in loc:
        if isinstance(item, str) and _MEMBER_LABEL.match(item) and item not in _UNION_TAGS:
            return item
    return None


def schema_problems(exc: ValidationError) -> list[tuple[str, str]]:
    """One (path, message) per field of a pydantic error; a value matching no member of a union gets one
    message listing the accepted forms (never pydantic's member labels)."""
    problems: list[tuple[str, str]] = []
    unions: dict[str, list[str]] = {}
    for err in exc.errors():
        path = _format_loc(err["loc"])
        member = _union_member(err["loc"])
        if member is not None:
            forms = unions.setdefault(path, [])
            readable = _readable_type(member)
            if readable not in forms:
                forms.append(readable)
            continue
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown field"
        problems.append((path, msg))
    for path, forms in unions.items():
        problems.append((path, "must be " + (", ".join(forms[:-1]) + " or " + forms[-1] if len(forms) > 1 else forms[0])))
    return problems


def read_yaml(path: str | Path) -> dict:
    """Read a config file into a mapping, with clear errors for every way that can fail.

    The file must be a regular file of at most :data:`MAX_CONFIG_BYTES` bytes; it is
    parsed with a ``yaml.SafeLoader`` that also refuses duplicate keys and deep nesting.
    """
    data = read_yaml_file(path, str(path), MAX_CONFIG_BYTES)
    if not isinstance(data, dict):
        raise ConfigError.single("(top level)", f"must be a mapping of fields, got {type(data).__name__}")
    return data


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``a.b.c=value`` overrides; each value is parsed as YAML (safe_load semantics)."""
    out = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError.single("--set", f"{item!r} is not of the form path.to.field=value")
        key, raw = item.split("=", 1)
        path = [k for k in key.strip().split(".") if k]
        if not path:
            raise ConfigError.single("--set", f"{item!r} names no field")
        if len(raw) > MAX_CONFIG_BYTES:
            raise ConfigError.single(key, f"override value is longer than {MAX_CONFIG_BYTES} characters")
        try:
            value = load_yaml_text(raw)
        except yaml.YAMLError as exc:
            raise ConfigError.single(key, f"override value {raw[:80]!r} is not valid YAML ({describe_yaml_error(exc)})") from None
        node = out
        for part in path[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[path[-1]] = value
    return out


def validate_schema(data: dict) -> ConfigSpec:
    """The mapping as a :class:`ConfigSpec`, or :class:`ConfigError` naming every field the schema refuses."""
    try:
        return ConfigSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(schema_problems(exc)) from None


def parse_config(data: dict, methods: list[str] | None = None) -> ConfigSpec:
    """Validate a mapping against the schema and the cross-field rules.

    Parameters
    ----------
    data : dict
        The config mapping (after overrides).
    methods : list of str, optional
        The methods that will actually run (``vmcdp run -m``); the method-dependent
        checks follow these. Default: the config's ``methods``.

    See Also
    --------
    scenario_from_mapping : validate and build the scenario, constructing the system once for both.
    """
    spec = validate_schema(data)
    problems = check_consistency(spec, methods)
    if problems:
        raise ConfigError(problems)
    return spec


def load_config(path: str | Path, overrides: list[str] | None = None, methods: list[str] | None = None) -> ConfigSpec:
    """Read, override and validate a config file (method-dependent checks for ``methods``, default the config's)."""
    return parse_config(apply_overrides(read_yaml(path), overrides or []), methods)


def check_and_build(spec: ConfigSpec, methods: list[str] | None = None) -> Scenario:
    """Check a schema-valid spec and build its scenario, on one system constructed once.

    The rules on the system section run first (a system cannot be constructed before they pass); then
    :func:`~vmcdp_cli.spec.build.build_system` constructs the system, with ``solver.id_steps`` resolved,
    and that same object goes to every other cross-field rule and into the scenario.

    Parameters
    ----------
    spec : ConfigSpec
        A spec that passed the schema (:func:`validate_schema`).
    methods : list of str, optional
        The methods that will run; the method-dependent rules follow these (default ``spec.methods``).

    Raises
    ------
    ConfigError
        Every problem found, each with its field path (the messages of :func:`parse_config`).
    """
    problems = system_section_problems(spec)
    if problems:
        raise ConfigError(problems)
    system = build_system(spec)
    problems = check_with_system(spec, system, methods)
    if problems:
        raise ConfigError(problems)
    return build_scenario(spec, system)


def scenario_from_mapping(data: dict, methods: list[str] | None = None) -> Scenario:
    """Validate a config mapping (after overrides) and build its scenario, the system constructed once."""
    return check_and_build(validate_schema(data), methods)


def load_scenario(path: str | Path, overrides: list[str] | None = None, methods: list[str] | None = None) -> Scenario:
    """Read, override, validate and build a config file: :func:`load_config` then :func:`build_scenario`,
    with one system for the checks and the scenario."""
    return scenario_from_mapping(apply_overrides(read_yaml(path), overrides or []), methods)
