"""What a parameter study is: the base config, the grid and Monte Carlo keys, and the cells they make.

A sweep is a base config (after ``--set`` overrides), a Cartesian grid of values
per key and Monte Carlo draws per key. It expands into cells, one config each:

* grid only: one cell per point of the Cartesian product (keys in the order given);
* Monte Carlo only: ``samples`` cells;
* both: every grid point with every sample; sample ``s`` uses the same draws at
  every grid point (common random numbers, so grid points are compared on the
  same draws).

Draws come from one ``numpy.random.default_rng(seed)``, sample by sample and,
within a sample, key by key in the order given, so a sweep is reproducible from
its seed. Every cell is validated exactly as ``vmcdp run`` validates a config
(schema, cross-field rules, building the scenario, the memory estimate) before
anything runs; the first bad cell is reported as ``cells.<id>.<field>: message``.

A sweep file (``--sweep FILE``, read with a YAML safe loader) holds the same
fields as the options::

    config: ../configs/uav.yaml        # relative to the sweep file
    methods: [id-vmc-vi, id-vi]
    set: {simulation.horizon: 10.0}    # fixed overrides
    grid: {adaptation.step_size: [...]}
    random: {adaptation.initial_estimate: "uniform(0.5, 1.5, scale=adaptation.true_values)"}
    samples: 50
    seed: 1
"""

from __future__ import annotations

import copy
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vmcdp_cli.spec.build import dump_config
from vmcdp_cli.spec.load import apply_overrides, check_and_build, parse_config, read_yaml, validate_schema
from vmcdp_cli.experiment.sweep.distributions import Distribution, parse_distribution, parse_random_option
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.experiment.estimate import check_memory, estimate_method
from vmcdp_cli.spec.inputs import MAX_YAML_BYTES, read_text_file
from vmcdp_cli.spec.safe_yaml import describe_yaml_error
from vmcdp_cli.methods import METHOD_NAMES
from vmcdp_cli.spec.yamlnum import load_yaml_text, load_yaml_value


class SweepFileSpec(BaseModel):
    """Schema of a sweep file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    config: str | None = Field(None, description="Base config, relative to the sweep file")
    methods: list[str] = []
    set: dict[str, Any] = {}
    grid: dict[str, list[Any]] = {}
    random: dict[str, str] = {}
    samples: int | None = Field(None, ge=1)
    seed: int | None = Field(None, ge=0)
    description: str = ""


@dataclass(frozen=True)
class SweepDefinition:
    """A parameter study before expansion.

    Attributes
    ----------
    config_path : str
        The base config file.
    base : dict
        The base config mapping after the fixed overrides.
    fixed : list of str
        The fixed overrides (``path=value``), sweep file first, then ``--set``.
    grid : dict of str to list
        Values per grid key, in the order given.
    random : dict of str to Distribution
        Distribution per Monte Carlo key, in the order given.
    samples : int
        Monte Carlo draws (0 without ``random``).
    seed : int
        Seed of the Monte Carlo draws (0 unless given, so that a rerun resumes the same draws).
    methods : list of str
    sweep_file : str or None
    """

    config_path: str
    base: dict
    fixed: list[str]
    grid: dict[str, list]
    random: dict[str, Distribution]
    samples: int
    seed: int | None
    methods: list[str]
    sweep_file: str | None = None
    description: str = ""

    @property
    def keys(self) -> list[str]:
        return list(self.grid) + [k for k in self.random if k not in self.grid]

    def as_dict(self) -> dict:
        """The definition as plain data (for manifest.json and for recognising the same sweep)."""
        return {
            "config": self.config_path,
            "sweep_file": self.sweep_file,
            "description": self.description,
            "set": list(self.fixed),
            "grid": {k: list(v) for k, v in self.grid.items()},
            "random": {k: d.text for k, d in self.random.items()},
            "samples": self.samples,
            "seed": self.seed,
            "methods": list(self.methods),
        }


@dataclass(frozen=True)
class Cell:
    """One config of a sweep.

    Attributes
    ----------
    id : str
        ``c0000``, ``c0001``, ...: the cell's directory name under ``DIR/cells``.
    params : dict
        Swept key -> value (plain Python numbers or lists).
    sample : int or None
        Monte Carlo sample index, None for a grid-only sweep.
    data : dict
        The full config mapping of the cell.
    config_text : str
        The resolved, validated config as written to the cell's ``config.yaml``.
    """

    id: str
    params: dict[str, Any]
    sample: int | None
    data: dict
    config_text: str = field(default="", compare=False)


def _plain(value):
    """Numbers and lists of numbers as plain Python (numpy scalars and arrays converted)."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.ndim else _plain(value.item())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _get(data: dict, path: str):
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(path)
        node = node[part]
    return node


def _set(data: dict, path: str, value) -> None:
    """Set ``a.b.c`` in ``data`` the way ``--set`` does (missing sections are created)."""
    parts = path.split(".")
    node = data
    for part in parts[:-1]:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[parts[-1]] = value


def _grid_item(item: str) -> tuple[str, list]:
    if "=" not in item:
        raise ConfigError.single("--grid", f"{item!r} is not of the form path.to.field=[v1, v2, ...]")
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        values = load_yaml_value(raw)
    except ValueError as exc:
        raise ConfigError.single("--grid", f"{key}: {exc}") from None
    if not isinstance(values, list) or not values:
        raise ConfigError.single("--grid", f"{key}: {raw!r} must be a non-empty YAML list, e.g. [1e-3, 2e-3]")
    return key, values


def read_sweep_file(path: str | Path) -> SweepFileSpec:
    """Read and check a sweep file; problems are ``sweep.<field>: message``.

    Read like a config (:func:`vmcdp_cli.spec.inputs.read_text_file`: a regular, non-empty UTF-8
    file within :data:`~vmcdp_cli.spec.inputs.MAX_YAML_BYTES`; duplicate keys and deep nesting
    refused), with the numeric loader that reads ``1e-3`` as a number.
    """
    if not Path(path).exists():
        raise ConfigError.single(str(path), "no such sweep file")
    text = read_text_file(path, MAX_YAML_BYTES)
    try:
        data = load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise ConfigError.single(str(path), describe_yaml_error(exc)) from None
    if not isinstance(data, dict):
        raise ConfigError.single(str(path), "must be a mapping of sweep fields")
    try:
        return SweepFileSpec.model_validate(data)
    except ValidationError as exc:
        problems = []
        for e in exc.errors():
            msg = "unknown field" if e["type"] == "extra_forbidden" else e["msg"]
            problems.append(("sweep." + ".".join(str(x) for x in e["loc"]), msg))
        raise ConfigError(problems) from None


def _yaml_value_text(value) -> str:
    return json.dumps(_plain(value))


def define_sweep(
    config: str | None,
    sweep_file: str | None = None,
    grid: list[str] | None = None,
    random: list[str] | None = None,
    samples: int | None = None,
    seed: int | None = None,
    methods: list[str] | None = None,
    overrides: list[str] | None = None,
) -> SweepDefinition:
    """Combine a sweep file (optional) and the command-line options into a definition.

    Options given on the command line are added to the sweep file's; a key given in both
    takes the command line's values; ``--method``, ``--samples`` and ``--seed`` replace the file's.
    """
    spec = read_sweep_file(sweep_file) if sweep_file else SweepFileSpec()
    if config is None:
        if spec.config is None:
            raise ConfigError.single("CONFIG", "give a config file (or a sweep file with a config: field)")
        config = str((Path(sweep_file).parent / spec.config)) if sweep_file else spec.config
    data = read_yaml(config)
    for key, value in spec.set.items():
        _set(data, key, value)
    base = apply_overrides(data, list(overrides or []))
    fixed = [f"{k}={_yaml_value_text(v)}" for k, v in spec.set.items()] + list(overrides or [])

    grid_values: dict[str, list] = {k: list(v) for k, v in spec.grid.items()}
    for key, values in spec.grid.items():
        if not values:
            raise ConfigError.single(f"sweep.grid.{key}", "must list at least one value")
    given: set[str] = set()
    for item in grid or []:
        key, values = _grid_item(item)
        if key in given:
            raise ConfigError.single("--grid", f"{key} is given twice; list all its values in one --grid")
        given.add(key)
        grid_values[key] = values
    dists: dict[str, Distribution] = {}
    for key, text in spec.random.items():
        try:
            dists[key] = parse_distribution(text)
        except ValueError as exc:
            raise ConfigError.single(f"sweep.random.{key}", str(exc)) from None
    drawn: set[str] = set()
    for item in random or []:
        key, dist = parse_random_option(item)
        if key in drawn:
            raise ConfigError.single("--random", f"{key} is given twice; give one distribution per key")
        drawn.add(key)
        dists[key] = dist
    both = sorted(set(grid_values) & set(dists))
    if both:
        raise ConfigError.single("--random", f"{both[0]} is both a grid key and a Monte Carlo key")

    if seed is not None and seed < 0:
        raise ConfigError.single("--seed", f"{seed}: must be >= 0 (a seed of numpy.random.default_rng)")
    n_samples = samples if samples is not None else spec.samples
    if dists and not n_samples:
        raise ConfigError.single("--samples", "give the number of Monte Carlo draws (--samples N) with --random")
    if not dists and samples:
        raise ConfigError.single("--samples", "only applies with --random")
    if not dists and not grid_values:
        raise ConfigError.single("--grid", "a sweep needs at least one --grid or --random key")
    chosen = list(methods) if methods else list(spec.methods)
    bad = [m for m in chosen if m not in METHOD_NAMES]
    if bad:
        raise ConfigError.single("--method", f"unknown method {bad[0]!r}; choose from {', '.join(METHOD_NAMES)}")
    if not chosen:
        chosen = list(parse_config(base).methods)
    return SweepDefinition(
        config_path=str(config),
        base=base,
        fixed=fixed,
        grid=grid_values,
        random=dists,
        samples=int(n_samples or 0) if dists else 0,
        seed=seed if seed is not None else (spec.seed if spec.seed is not None else 0),
        methods=list(dict.fromkeys(chosen)),
        sweep_file=str(sweep_file) if sweep_file else None,
        description=spec.description,
    )


def _lookup_scale(data: dict, key: str, dist: Distribution) -> np.ndarray | None:
    if dist.scale is None:
        return None
    parent = key.rsplit(".", 1)[0] + "." if "." in key else ""
    for path in (dist.scale, parent + dist.scale):
        try:
            value = _get(data, path)
        except KeyError:
            continue
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"scale field {path} is not numeric") from None
        if arr.ndim > 1:
            raise ValueError(f"scale field {path} must be a number or a flat list")
        return arr
    raise ValueError(f"scale={dist.scale} names no field of the config")


def draw_samples(definition: SweepDefinition) -> list[dict[str, np.ndarray]]:
    """The unscaled Monte Carlo draws, one mapping key -> array per sample (reproducible from the seed)."""
    rng = np.random.default_rng(definition.seed)
    shapes = {}
    for key, dist in definition.random.items():
        try:
            field_value = _get(definition.base, key)
        except KeyError:
            field_value = None
        try:
            shapes[key] = dist.shape(_lookup_scale(definition.base, key, dist), field_value)
        except ValueError as exc:
            raise ConfigError.single(f"--random {key}", str(exc)) from None
    return [
        {key: dist.draw(rng, shapes[key]) for key, dist in definition.random.items()}
        for _ in range(definition.samples)
    ]


#: Most cells a sweep may have unless ``--max-cells`` raises it: every cell is validated before anything
#: runs and gets a directory, so the count is decided before any cell is built.
MAX_CELLS = 10_000


def cell_count(definition: SweepDefinition) -> int:
    """The number of cells: the product of the grid's value counts times the samples (no cell is built)."""
    count = 1
    for values in definition.grid.values():
        count *= len(values)
    return count * (definition.samples if definition.random else 1)


def check_cell_count(definition: SweepDefinition, max_cells: int = MAX_CELLS) -> int:
    """The cell count, refused (``--max-cells``) above ``max_cells``, before any cell is built."""
    count = cell_count(definition)
    if count > max_cells:
        sizes = [str(len(v)) for v in definition.grid.values()] + ([f"{definition.samples} samples"] if definition.random else [])
        raise ConfigError.single(
            "--max-cells", f"the sweep has {count} cells ({' x '.join(sizes)}), more than the limit of {max_cells}; "
            f"pass --max-cells {count} to run them all, or sweep fewer values"
        )  # fmt: skip
    return count


def expand_cells(definition: SweepDefinition, max_cells: int = MAX_CELLS) -> list[Cell]:
    """Every cell's config mapping (not yet validated), in a fixed order; refused above ``max_cells`` cells."""
    check_cell_count(definition, max_cells)
    grid_points = list(itertools.product(*definition.grid.values())) if definition.grid else [()]
    draws = draw_samples(definition) if definition.random else [None]
    cells = []
    width = max(4, len(str(len(grid_points) * len(draws) - 1)))
    for point in grid_points:
        for sample, drawn in enumerate(draws):
            data = copy.deepcopy(definition.base)
            params: dict[str, Any] = {}
            for key, value in zip(definition.grid, point):
                _set(data, key, _plain(value))
                params[key] = _plain(value)
            if drawn is not None:
                for key, raw in drawn.items():
                    dist = definition.random[key]
                    scale = _lookup_scale(data, key, dist)
                    value = raw * scale if scale is not None else raw
                    _set(data, key, _plain(value))
                    params[key] = _plain(value)
            cells.append(Cell(f"c{len(cells):0{width}d}", params, sample if drawn is not None else None, data))
    return cells


def _describe(params: dict) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in params.items())


def validate_cells(cells: list[Cell], methods: list[str]) -> list[Cell]:
    """Validate every cell as ``vmcdp run`` would; return the cells with their resolved config text.

    Raises
    ------
    ConfigError
        For the first invalid cell, each problem as ``cells.<id>.<field>``, with the cell's values
        and the number of other invalid cells.
    """
    checked, first_bad, bad_count = [], None, 0
    seen: dict[str, str | ConfigError] = {}  # canonical config -> its resolved text, or its error
    for cell in cells:
        key = json.dumps(cell.data, sort_keys=True, default=repr)
        if key not in seen:  # cells that share a config are validated once
            try:
                spec = validate_schema(cell.data)
                scenario = check_and_build(spec)  # the system constructed once for the checks and the run
                check_memory({m: estimate_method(scenario, m) for m in methods})
                seen[key] = dump_config(spec)
            except ConfigError as exc:
                seen[key] = exc
        found = seen[key]
        if isinstance(found, ConfigError):
            bad_count += 1
            if first_bad is None:
                first_bad = (cell, found)
            continue
        checked.append(Cell(cell.id, cell.params, cell.sample, cell.data, found))
    if first_bad is not None:
        cell, exc = first_bad
        problems = [(f"cells.{cell.id}.{path}" if path else f"cells.{cell.id}", msg) for path, msg in exc.problems]
        note = f"cell {cell.id} is {_describe(cell.params)}"
        if bad_count > 1:
            note += f"; {bad_count - 1} more of the {len(cells)} cells are invalid too"
        problems.append(("", note + "; nothing was run"))
        raise ConfigError(problems)
    return checked
