"""The paper's tables as data: ``configs/paper_tables.yaml``, read, checked and turned into numbers.

A config that reproduces one of the paper's tables names it in ``paper_reference``; the compare
table (:mod:`vmcdp_cli.experiment.compare`) puts the paper's values beside vmcdp's. The values live
in the YAML file, never in code. Each table holds, per method, the search space as the paper writes
it, the CPU time per step (seconds), the memory (``"3.15 MiB"``: a number and a binary unit) and the
performance index, plus the ratios the paper's text states and its footnotes.
"""

from __future__ import annotations

import re
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.load import schema_problems
from vmcdp_cli.spec.inputs import read_yaml_file

#: Bytes per unit of a memory value in the paper's tables.
_UNITS = {"B": 1, "KiB": 2**10, "MiB": 2**20, "GiB": 2**30}


def parse_bytes(text: str | float) -> float:
    """A memory value of the paper's tables in bytes: ``"3.15 MiB"`` -> 3303014.4; a number is taken as bytes.

    Raises
    ------
    ConfigError
        Naming ``paper_tables`` when the text is not a number followed by B, KiB, MiB or GiB.
    """
    if isinstance(text, (int, float)):
        return float(text)
    m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(B|KiB|MiB|GiB)\s*", str(text))
    if not m:
        raise ConfigError.single("paper_tables", f"cannot read the memory value {text!r}")
    return float(m.group(1)) * _UNITS[m.group(2)]


class PaperMethod(BaseModel):
    """One method's row of a paper table."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    search_space: str
    cpu_time_per_step: float = Field(gt=0)
    memory: str | float
    performance_index: float


class PaperTable(BaseModel):
    """One table of ``paper_tables.yaml``: the paper's numbers per method."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    title: str
    methods: dict[str, PaperMethod] = Field(min_length=1)
    text_ratios: dict[str, dict[str, int | float]] = {}
    footnotes: list[str] = []


def load_paper(config_path: Path, key: str | None) -> dict | None:
    """The paper's table ``key`` from ``paper_tables.yaml`` beside the config (or in ./configs), checked.

    Parameters
    ----------
    config_path : Path
        The config file; its folder is searched first.
    key : str or None
        The config's ``paper_reference``; None or empty gives None (a table of vmcdp's columns only).

    Returns
    -------
    dict or None
        :class:`PaperTable` as a plain dict (``title``, ``methods``, ``text_ratios``, ``footnotes``).

    Raises
    ------
    ConfigError
        When the file is missing, is not a mapping, lacks ``key``, or the table breaks the schema
        (each problem named by file and field path).
    """
    if not key:
        return None
    for folder in (config_path.parent, Path("configs")):
        f = folder / "paper_tables.yaml"
        if f.is_file():
            tables = read_yaml_file(f)
            if not isinstance(tables, dict):
                raise ConfigError.single(str(f), "must be a mapping of table names to tables")
            if key not in tables:
                raise ConfigError.single("paper_reference", f"{key!r} is not a table in {f}")
            try:
                table = PaperTable.model_validate(tables[key]).model_dump()
            except ValidationError as exc:
                raise ConfigError([(f"{f}: {key}.{p}" if p else f"{f}: {key}", m) for p, m in schema_problems(exc)]) from None
            for m, entry in table["methods"].items():
                try:
                    parse_bytes(entry["memory"])
                except ConfigError:
                    raise ConfigError.single(f"{f}: {key}.methods.{m}.memory", f"cannot read {entry['memory']!r} "
                                             "(write e.g. '3.15 MiB')") from None  # fmt: skip
            return table
    raise ConfigError.single("paper_reference", "paper_tables.yaml not found beside the config or in configs/")
