"""``configs/rl_reference.yaml``: published reinforcement-learning returns per gymnasium environment id (issue 27).

The file holds, per environment id, the mean and standard deviation of the return each published agent
reached, and where the numbers come from; the values live in that file, never in code. It is read here, in
the spec layer, so that both ``compare`` (its returns table, :mod:`vmcdp_cli.experiment.rl_reference`) and
``plot`` (the published means on the histogram of returns, :mod:`vmcdp_cli.plots.episodes`) read it the
same way and with the same checks.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.inputs import read_yaml_file
from vmcdp_cli.spec.load import schema_problems

#: The file of published returns, looked up beside the config, then in ./configs.
RL_REFERENCE_FILE = "rl_reference.yaml"


class RLEntry(BaseModel):
    """One agent's published return: mean and standard deviation over its evaluation episodes."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    mean: float
    std: float = Field(ge=0)


class RLEnvironment(BaseModel):
    """The published returns on one environment."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    source: str = Field(min_length=1)
    agents: dict[str, RLEntry] = Field(min_length=1)
    note: str | None = None


def load_rl_reference(config_path: Path, env_id: str) -> dict | None:
    """The published returns of ``env_id`` from ``rl_reference.yaml`` beside the config (or in ./configs).

    Parameters
    ----------
    config_path : Path
        The config (of a compare) or a result directory's ``config.yaml`` (of a plot): the file is looked
        for in its folder first, then in ``./configs``; the first file found is the one read.
    env_id : str
        The gymnasium environment id (``plant.id``).

    Returns
    -------
    dict or None
        :class:`RLEnvironment` as a plain dict (``source``, ``agents``, ``note``); None when no file is
        found or it has no entry for ``env_id``.

    Raises
    ------
    ConfigError
        The file is not a mapping, or the entry breaks the schema (named by file and field path).
    """
    for folder in (Path(config_path).parent, Path("configs")):
        f = folder / RL_REFERENCE_FILE
        if f.is_file():
            data = read_yaml_file(f)
            if not isinstance(data, dict) or not isinstance(data.get("environments", {}), dict):
                raise ConfigError.single(str(f), "must be a mapping with an 'environments' mapping of ids to entries")
            entry = data.get("environments", {}).get(env_id)
            if entry is None:
                return None
            try:
                return RLEnvironment.model_validate(entry).model_dump()
            except ValidationError as exc:
                raise ConfigError([(f"{f}: environments.{env_id}.{p}".rstrip("."), m)
                                   for p, m in schema_problems(exc)]) from None  # fmt: skip
    return None
