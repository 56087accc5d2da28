"""What the figures need to know that only the built scenario knows, written by the run, read by ``plot``.

``vmcdp plot`` draws from result files only and builds nothing (issue 25): the config is read as
data (``config.yaml``: the command, the initial state, the state bounds, the obstacles, the time
step), and what a figure needs beyond it (the names of the states, controls and parameters of a
built-in system, the control box, the planning coordinates, the angle states, the reference point
of the PCP line, computed when the scenario was built) the run writes into ``manifest.json`` under
:data:`MANIFEST_KEY`: :func:`problem_facts` when the run starts, :func:`read_problem_facts` when a
directory is plotted. A directory whose manifest lacks them (a run of a vmcdp before this field, or
files written by hand) is the one case where plot builds the scenario, once, to learn them
(:func:`vmcdp_cli.plots.run.legacy_facts`, with a warning saying so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from vmcdp_cli.errors import ConfigError

#: The field of ``manifest.json`` that holds the facts.
MANIFEST_KEY = "problem"


@dataclass(frozen=True)
class ProblemFacts:
    """The scenario's facts a figure draws with.

    Attributes
    ----------
    kind : str
        ``system.kind`` of the config (``uav_rates``, ``skid_steer``, ``linear``, ``expression``).
    state_names, control_names, param_names : tuple of str, lengths (n,), (m,), (p,)
    u_lower, u_upper : tuple of float, length (m,)
        The control box.
    plan_dims : tuple of int, length (k,)
        The state indices of the planning coordinates (the command's components).
    angle_dims : tuple of int
        The state indices that are angles (drawn wrapped).
    reference_point : tuple of float, length (k,), or None
        The fixed reference point of the PCP line, None where the reference follows the state.
    """

    kind: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    param_names: tuple[str, ...]
    u_lower: tuple[float, ...]
    u_upper: tuple[float, ...]
    plan_dims: tuple[int, ...]
    angle_dims: tuple[int, ...]
    reference_point: tuple[float, ...] | None

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def m(self) -> int:
        """Number of controls."""
        return len(self.control_names)

    @property
    def p(self) -> int:
        """Number of uncertain parameters."""
        return len(self.param_names)

    def columns(self) -> list[str]:
        """The ``trajectory.csv`` columns a figure draws: ``x0..``, ``xd0..``, ``u0..``, ``theta_err0..``."""
        return ([f"x{i}" for i in range(self.n)] + [f"xd{i}" for i in range(len(self.plan_dims))]
                + [f"u{j}" for j in range(self.m)] + [f"theta_err{i}" for i in range(self.p)])  # fmt: skip

    def beyond_columns(self) -> list[str]:
        """The first column past each group of :meth:`columns` (present only in another run's file)."""
        return [f"x{self.n}", f"xd{len(self.plan_dims)}", f"u{self.m}", f"theta_err{self.p}"]

    def to_json(self) -> dict:
        """The facts as the JSON object of ``manifest.json``."""
        return {
            "kind": self.kind,
            "state_names": list(self.state_names),
            "control_names": list(self.control_names),
            "param_names": list(self.param_names),
            "u_lower": list(self.u_lower),
            "u_upper": list(self.u_upper),
            "plan_dims": list(self.plan_dims),
            "angle_dims": list(self.angle_dims),
            "reference_point": None if self.reference_point is None else list(self.reference_point),
        }


def problem_facts(scenario) -> dict:
    """The facts of a built scenario, as :data:`MANIFEST_KEY` of ``manifest.json`` holds them.

    Parameters
    ----------
    scenario : vmcdp_cli.control.scenario.Scenario
        The scenario the run simulates.

    Returns
    -------
    dict
        :meth:`ProblemFacts.to_json` of its system, its config's ``system.kind`` and its reference point.
    """
    system = scenario.problem.system
    ref = scenario.reference_point
    return ProblemFacts(
        kind=str(scenario.config["system"]["kind"]),
        state_names=tuple(str(s) for s in system.state_names),
        control_names=tuple(str(s) for s in system.control_names),
        param_names=tuple(str(s) for s in system.param_names),
        u_lower=tuple(float(v) for v in system.u_lower),
        u_upper=tuple(float(v) for v in system.u_upper),
        plan_dims=tuple(int(d) for d in system.plan_dims),
        angle_dims=tuple(int(d) for d in system.angle_dims),
        reference_point=None if ref is None else tuple(float(v) for v in ref),
    ).to_json()


def _names(data: dict, field: str, where: str) -> tuple[str, ...]:
    value = data.get(field)
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError.single(f"{where}.{field}", "must be a list of names")
    return tuple(value)


def _numbers(value, field: str, where: str, length: int) -> tuple[float, ...]:
    ok = isinstance(value, list) and len(value) == length
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v) for v in value)
    if not ok:
        raise ConfigError.single(f"{where}.{field}", f"must be a list of {length} numbers")
    return tuple(float(v) for v in value)


def _indices(data: dict, field: str, where: str, n: int) -> tuple[int, ...]:
    value = data.get(field)
    ok = isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < n for v in value)
    if not ok:
        raise ConfigError.single(f"{where}.{field}", f"must be a list of state indices (0 to {n - 1})")
    return tuple(value)


def has_problem_facts(manifest: dict | None) -> bool:
    """Whether a parsed manifest holds the facts (a run of this vmcdp); malformed ones count, and are refused on reading."""
    return manifest is not None and MANIFEST_KEY in manifest


def read_problem_facts(manifest: dict | None, path: Path) -> ProblemFacts:
    """The facts a run wrote into its manifest, each field checked.

    Parameters
    ----------
    manifest : dict or None
        The parsed ``manifest.json`` (None when the directory has none).
    path : Path
        ``manifest.json``, named in the errors.

    Raises
    ------
    ConfigError
        Naming ``manifest.json`` (and the field) when the facts are missing (see :func:`has_problem_facts`)
        or malformed.
    """
    if not has_problem_facts(manifest):
        what = "does not exist" if manifest is None else f"has no {MANIFEST_KEY!r} field"
        raise ConfigError.single(str(path), f"{what} (the facts of the problem a run writes for plot)")
    data = manifest[MANIFEST_KEY]
    where = f"{path}: {MANIFEST_KEY}"
    if not isinstance(data, dict):
        raise ConfigError.single(where, "must be a mapping")
    if not isinstance(data.get("kind"), str):
        raise ConfigError.single(f"{where}.kind", "must be the config's system kind")
    states = _names(data, "state_names", where)
    controls = _names(data, "control_names", where)
    n, m = len(states), len(controls)
    plan = _indices(data, "plan_dims", where, n)
    ref = data.get("reference_point")
    return ProblemFacts(
        kind=data["kind"],
        state_names=states,
        control_names=controls,
        param_names=_names(data, "param_names", where),
        u_lower=_numbers(data.get("u_lower"), "u_lower", where, m),
        u_upper=_numbers(data.get("u_upper"), "u_upper", where, m),
        plan_dims=plan,
        angle_dims=_indices(data, "angle_dims", where, n),
        reference_point=None if ref is None else _numbers(ref, "reference_point", where, len(plan)),
    )
