"""YAML problem specs: loading, overrides, the pydantic schema and building a :class:`Problem`.

Configs are read with ``yaml.safe_load`` only; nothing from a config is ever
evaluated or executed. Every problem found is reported as ``path.to.field:
message`` through :class:`~vmcdp_cli.errors.ConfigError`.
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.model.constraints import CircleObstacle, ConstraintSet, StateBox
from vmcdp_cli.model.costs import ExpressionCost, MinimumTimeCost, QuadraticTrackingCost
from vmcdp_cli.errors import ConfigError, ConfigWarning
from vmcdp_cli.expr.expressions import ExpressionError, check_name, parse
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.spec.inputs import MAX_YAML_BYTES, read_yaml_file
from vmcdp_cli.model.problem import NMPCSettings, Problem, SolverSettings
from vmcdp_cli.model.reference import ReferenceRule, tangent_to_obstacle
from vmcdp_cli.spec.safe_yaml import describe_yaml_error, load_yaml_text
from vmcdp_cli.model.tracking import cost_tracked_dims, plan_angles
from vmcdp_cli.model.systems import LinearSystem, SkidSteer, UAVRates
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.methods import BASELINE_NAMES, NMPC_SOLVERS, QP_SOLVERS, method_row, nmpc_solver_of
from vmcdp_cli.planning import METHODS, method_unavailable
from vmcdp_cli.model.systems.expression import ExpressionSystem
from vmcdp_cli.control.scenario import Scenario, SimulationSettings

#: Larger config files are refused before parsing.
MAX_CONFIG_BYTES = MAX_YAML_BYTES
#: Most nodes on one axis of a state grid, an action grid or the PCP (the product is bounded by memory).
MAX_AXIS_NODES = 1_000_000
#: Largest ``solver.id_steps``.
MAX_ID_STEPS = 16
#: Most closed-loop steps (``simulation.horizon / simulation.dt``) of one run.
MAX_STEPS = 10_000_000

METHOD_NAMES = METHODS  # the registry in vmcdp_cli.planning
Method = Literal[METHODS]


class Strict(BaseModel):
    # Infinite and NaN numbers are refused in every field: no quantity of a config may be unbounded.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _check_node_counts(v):
    counts = v if isinstance(v, list) else [v]
    if any(c < 2 for c in counts):
        raise ValueError("must be >= 2")
    if any(c > MAX_AXIS_NODES for c in counts):
        raise ValueError(f"must be <= {MAX_AXIS_NODES} per axis")
    return v


# ---------------------------------------------------------------- systems
class UAVRatesSpec(Strict):
    """Paper eq. 47. Parameters: (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) in kg m^2."""

    kind: Literal["uav_rates"]
    u_max: float | list[float] = Field(0.8, description="Torque limit per axis, N m")

    @field_validator("u_max")
    @classmethod
    def _positive(cls, v):
        if np.any(np.asarray(v, dtype=float) <= 0):
            raise ValueError("must be > 0")
        if isinstance(v, list) and len(v) != 3:
            raise ValueError("must have 3 entries (one per axis)")
        return v


class SkidSteerSpec(Strict):
    """Paper eq. 50. Parameter: the turn-rate bias b_c in rad/s."""

    kind: Literal["skid_steer"]
    v_max: float = Field(2.0, gt=0, description="Speed limit, m/s (speed is >= 0)")
    omega_max_deg: float = Field(30.0, gt=0, description="Turn-rate limit, deg/s")


class LinearSpec(Strict):
    """``x+ = A x + B u`` with a control box; no uncertain parameters."""

    kind: Literal["linear"]
    A: list[list[float]]
    B: list[list[float]]
    u_lower: list[float]
    u_upper: list[float]


class ExpressionSystemSpec(Strict):
    """A system written as expressions: ``x+ = F(x, theta) + G(x, theta) u``.

    ``drift`` has one expression per state, ``input_matrix`` one row per state with
    one expression per control. They may use the state, parameter and constant
    names, ``T`` (the time step), ``pi``, numbers, ``+ - * / **`` and the
    functions sin, cos, tan, asin, acos, atan, atan2, sinh, cosh, tanh, exp, log,
    sqrt, abs, sign, min and max.
    """

    kind: Literal["expression"]
    states: list[str] = Field(min_length=1)
    controls: list[str] = Field(min_length=1)
    parameters: list[str] = []
    constants: dict[str, float] = {}
    angles: list[str] = Field([], description="States whose differences wrap to (-pi, pi]")
    drift: list[str | float]
    input_matrix: list[list[str | float]]
    u_lower: list[float]
    u_upper: list[float]


SystemSpec = Annotated[
    Union[UAVRatesSpec, SkidSteerSpec, LinearSpec, ExpressionSystemSpec], Field(discriminator="kind")
]


# ------------------------------------------------------------------ costs
class QuadraticCostSpec(Strict):
    """``l = (z_d - z)^T Q (z_d - z) + u^T R u``; Q and R as matrices or diagonals."""

    kind: Literal["quadratic"]
    Q: list[list[float]] | list[float]
    R: list[list[float]] | list[float]


class MinimumTimeCostSpec(Strict):
    """``l = 1``: the performance index is the elapsed time."""

    kind: Literal["minimum_time"]


class ExpressionCostSpec(Strict):
    """``l = state + control``: ``state`` over the state names and ``<name>_d`` (the command),
    ``control`` over the control names; both may use the system's constants and ``T``."""

    kind: Literal["expression"]
    state: str | float = "0"
    control: str | float = "0"


CostSpec = Annotated[
    Union[QuadraticCostSpec, MinimumTimeCostSpec, ExpressionCostSpec], Field(discriminator="kind")
]


# ------------------------------------------------------------ constraints
class CircleSpec(Strict):
    center: tuple[float, float]
    radius: float = Field(gt=0)
    dims: tuple[int, int] = (0, 1)
    name: str | None = None


class StateBoundsSpec(Strict):
    lower: list[float]
    upper: list[float]
    dims: list[int]


class ConstraintsSpec(Strict):
    obstacles: list[CircleSpec] = []
    state_bounds: StateBoundsSpec | None = None


# ------------------------------------------------------------------ grids
class GridSpec(Strict):
    lower: list[float]
    upper: list[float]
    nodes: int | list[int]

    @field_validator("nodes")
    @classmethod
    def _nodes(cls, v):
        return _check_node_counts(v)


class ActionGridSpec(Strict):
    nodes: int | list[int]
    lower: list[float] | None = None
    upper: list[float] | None = None

    @field_validator("nodes")
    @classmethod
    def _nodes(cls, v):
        return _check_node_counts(v)


class PCPSpec(Strict):
    nodes: int = Field(ge=2, le=MAX_AXIS_NODES)
    v_max: float = Field(1.0, gt=0)


class ReferenceSpec(Strict):
    """The VMC reference state: the current state, a fixed point, or a geometric rule."""

    rule: Literal["current_state", "point", "tangent_to_obstacle"] = "current_state"
    point: list[float] | None = None
    obstacle: int | None = Field(None, ge=0, description="Index into constraints.obstacles")
    line_dim: int = Field(1, ge=0, le=1)
    line_value: float = 0.0
    side: Literal["upper", "lower"] = "upper"
    keep_clear: bool = Field(
        True,
        description="When the line from the reference to the command crosses an obstacle, re-choose the reference "
        "on a tangent from the command (docs/method.md)",
    )
    margin: float = Field(0.01, ge=0, description="Relative inflation of obstacle radii for those tangent lines")


class CommandStepSpec(Strict):
    t: float = Field(ge=0)
    value: list[float]


class CommandSpec(Strict):
    """Piecewise-constant command: each step holds from its time until the next step.

    ``waypoints`` are states-to-go (planning coordinates) reached in order from t = 0, each
    within ``simulation.target_tol``, before the command steps take over.
    """

    steps: list[CommandStepSpec] = Field(min_length=1)
    waypoints: list[list[float]] = Field([], description="States-to-go reached in order before the command")


class LookaheadSpec(Strict):
    max_steps: int = Field(60, ge=1, le=1_000_000)
    reach_tol: float = Field(1e-6, gt=0)
    prune: bool = Field(True, description="Drop rollouts an admissible lower bound shows cannot win")


class VISpec(Strict):
    """Classical VI's iteration scheme (issue 30): the same fixed point and stopping rule either way."""

    scheme: Literal["modified_policy_iteration", "value_iteration"] = Field(
        "modified_policy_iteration",
        description="modified_policy_iteration: each full Bellman sweep (the greedy improvement, with the action "
        "search) is followed by cheap sweeps that evaluate its greedy policy; value_iteration: full Bellman sweeps "
        "only (the reference). Both stop when a full sweep changes V by less than tol",
    )
    evaluation_sweeps: int = Field(
        20, ge=0, le=1_000_000_000,
        description="Most policy-evaluation sweeps after each improvement sweep (modified_policy_iteration; they "
        "stop earlier once a sweep changes V by less than tol); 0 is value iteration",
    )


class SolverSpec(Strict):
    tol: float = Field(1e-6, gt=0)
    max_sweeps: int = Field(1000, ge=1, le=1_000_000_000)
    warm_start: bool = True
    penalty: float = Field(1e3, gt=0)
    chunk_mib: float = Field(32.0, gt=0, le=2**20)
    backend: Literal["numba", "numpy"] = "numba"
    lookahead: LookaheadSpec = LookaheadSpec()
    vi: VISpec = VISpec()
    id_steps: Union[Literal["auto"], Annotated[int, Field(ge=1, le=MAX_ID_STEPS)]] = Field(
        "auto",
        description="Steps r of the inverse-dynamics law: 1 is the paper's eq. 7; r > 1 takes the first of r controls "
        "that reach the state-to-reach in r steps (expression and linear systems); auto: 1 where G has rank n, "
        "else the controllability index",
    )
    saturation: Literal["per_axis", "scale"] = Field(
        "per_axis",
        description="How the ID law brings its control into the box: clip each component, or scale the vector "
        "back along its direction (from 0 when 0 is inside the box, else from the box centre)",
    )


class AdaptationSpec(Strict):
    """Eq. 40: ``theta <- theta - alpha (du/dtheta)^T (dx/du)^T x_tilde``."""

    enabled: bool = True
    derivative: Literal["predicted", "target"] = Field(
        "predicted",
        description="du/dtheta of the ID law toward the nominal prediction under the applied control (eq. 34-35, "
        "the paper's form) or toward the chosen state-to-reach",
    )
    true_values: list[float] = []
    initial_estimate: list[float] = []
    step_size: float | list[float] | list[list[float]] = 0.0
    lower: list[float] | None = None
    upper: list[float] | None = None
    max_consecutive_rejections: int = Field(
        25, ge=1, le=1_000_000_000, description="Fail (exit 1) when this many updates in a row are refused: the estimate diverged"
    )


class NMPCSpec(Strict):
    """The nmpc baselines: direct multiple shooting on CasADi (see vmcdp_cli.planning.baselines.nmpc, nmpc_fatrop, nmpc_rti)."""

    horizon: int = Field(NMPCSettings.horizon, ge=1, le=1000, description="Prediction steps N")
    terminal_weight: float = Field(
        NMPCSettings.terminal_weight, ge=0, description="Terminal cost = terminal_weight * T * l_x(x_N)"
    )
    max_iter: int = Field(
        NMPCSettings.max_iter, ge=1,
        description="IPOPT / FATROP iteration limit per planning step; SQP iterations of sqp_rti's first step",
    )  # fmt: skip
    tol: float = Field(
        NMPCSettings.tol, gt=0,
        description="IPOPT / FATROP convergence tolerance; largest SQP step that ends sqp_rti's first step",
    )  # fmt: skip
    constraint_tol: float = Field(
        NMPCSettings.constraint_tol, gt=0,
        description="An uncertified IPOPT / FATROP point is still used when its constraint violation is below this",
    )  # fmt: skip
    obstacle_margin: float = Field(
        NMPCSettings.obstacle_margin, ge=0, description="Clearance added to every obstacle radius in the predictions"
    )
    solver: Literal[NMPC_SOLVERS] = Field(
        NMPCSettings.solver,
        description="How method nmpc solves its program: ipopt or fatrop to convergence, or sqp_rti (one "
        "Gauss-Newton SQP step per planning step); nmpc-fatrop and nmpc-rti pin fatrop and sqp_rti",
    )
    qp_solver: Literal[QP_SOLVERS] | None = Field(
        None,
        description="CasADi QP plugin of sqp_rti (default hpipm); only with a method that runs sqp_rti",
    )


class SimulationSpec(Strict):
    dt: float = Field(gt=0, description="Time step T, s")
    horizon: float = Field(gt=0, description="Simulated time, s")
    initial_state: list[float]
    stop_at_target: bool = False
    target_tol: float = Field(0.1, gt=0, description="Distance to the command that counts as arrival")
    max_off_grid_steps: int = Field(20, ge=1, le=1_000_000_000, description="Fail after this many consecutive steps off the grid")
    error_dims: list[int] | None = Field(
        None,
        description="Command components (planning-coordinate indices) that errors and arrival use; "
        "default: those the cost tracks",
    )


class ConfigSpec(Strict):
    name: str = "problem"
    paper_reference: str | None = Field(
        None, description="Key in configs/paper_tables.yaml of the paper's table this problem reproduces"
    )
    system: SystemSpec
    cost: CostSpec
    constraints: ConstraintsSpec = ConstraintsSpec()
    grid: GridSpec
    action_grid: ActionGridSpec | None = None
    pcp: PCPSpec
    reference: ReferenceSpec = ReferenceSpec()
    command: CommandSpec
    solver: SolverSpec = SolverSpec()
    adaptation: AdaptationSpec = AdaptationSpec()
    simulation: SimulationSpec
    nmpc: NMPCSpec = NMPCSpec()
    methods: list[Method] = Field(default_factory=lambda: ["id-vmc-vi", "id-vi"], min_length=1)

    @field_validator("methods")
    @classmethod
    def _unique_methods(cls, v):
        return unique_methods(v, "methods")


def unique_methods(methods: list[str], where: str) -> list[str]:
    """``methods`` without repeats (first occurrence kept); warns (ConfigWarning) about each repeat."""
    seen: list[str] = []
    for m in methods:
        if m in seen:
            warnings.warn(f"{where}: {m!r} is listed more than once; it runs once", ConfigWarning, stacklevel=2)
        else:
            seen.append(m)
    return seen


# ------------------------------------------------------------- loading
_UNION_TAGS = {"uav_rates", "skid_steer", "linear", "expression", "quadratic", "minimum_time"}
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


def parse_config(data: dict, methods: list[str] | None = None) -> ConfigSpec:
    """Validate a mapping against the schema and the cross-field rules.

    Parameters
    ----------
    data : dict
        The config mapping (after overrides).
    methods : list of str, optional
        The methods that will actually run (``vmcdp run -m``); the method-dependent
        checks follow these. Default: the config's ``methods``.
    """
    try:
        spec = ConfigSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(schema_problems(exc)) from None
    problems = check_consistency(spec, methods)
    if problems:
        raise ConfigError(problems)
    return spec


def load_config(path: str | Path, overrides: list[str] | None = None, methods: list[str] | None = None) -> ConfigSpec:
    """Read, override and validate a config file (method-dependent checks for ``methods``, default the config's)."""
    return parse_config(apply_overrides(read_yaml(path), overrides or []), methods)


# ----------------------------------------------------- cross-field rules
def _matrix(value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    return np.diag(a) if a.ndim == 1 else a


def make_system(spec: ConfigSpec) -> ControlAffineSystem:
    s, dt = spec.system, spec.simulation.dt
    sat = spec.solver.saturation
    if isinstance(s, UAVRatesSpec):
        return UAVRates(dt=dt, u_max=s.u_max, saturation=sat)
    if isinstance(s, SkidSteerSpec):
        return SkidSteer(dt=dt, v_max=s.v_max, omega_max=np.deg2rad(s.omega_max_deg), saturation=sat)
    if isinstance(s, ExpressionSystemSpec):
        try:
            return ExpressionSystem(
                s.states, s.controls, s.parameters, s.constants, s.drift, s.input_matrix, s.u_lower, s.u_upper, dt,
                s.angles, compiled=spec.solver.backend == "numba", saturation=sat,
            )  # fmt: skip
        except ExpressionError as exc:
            raise ConfigError.single("system", str(exc)) from None
    return LinearSystem(s.A, s.B, s.u_lower, s.u_upper, dt, saturation=sat)


def _check_expression_system(s: ExpressionSystemSpec) -> list[tuple[str, str]]:
    """Names, shapes and every expression of an expression system, each with its own path."""
    out: list[tuple[str, str]] = []
    seen: set[str] = set()
    for group in ("states", "controls", "parameters"):
        for i, name in enumerate(getattr(s, group)):
            why = check_name(name)
            if why is None and name in seen:
                why = f"{name!r} is declared twice"
            if why:
                out.append((f"system.{group}.{i}", why))
            seen.add(name)
    for name in s.constants:
        why = check_name(name) or (f"{name!r} is declared twice" if name in seen else None)
        if why:
            out.append((f"system.constants.{name}", why))
        seen.add(name)
    for i, a in enumerate(s.angles):
        if a not in s.states:
            out.append((f"system.angles.{i}", f"{a!r} is not a state"))
    n, m = len(s.states), len(s.controls)
    if len(s.drift) != n:
        out.append(("system.drift", f"needs one expression per state ({n}), got {len(s.drift)}"))
    if len(s.input_matrix) != n or any(len(r) != m for r in s.input_matrix):
        out.append(("system.input_matrix", f"must be {n} rows of {m} expressions (states x controls)"))
    if len(s.u_lower) != m or len(s.u_upper) != m:
        out.append(("system.u_lower", f"u_lower and u_upper need {m} entries"))
    elif np.any(np.asarray(s.u_lower) >= np.asarray(s.u_upper)):
        out.append(("system.u_upper", "must exceed u_lower"))
    if out:
        return out
    import sympy as sp

    symbols = {name: sp.Symbol(name) for name in [*s.states, *s.parameters]}
    symbols.update({name: sp.Float(v) for name, v in s.constants.items()})
    symbols["T"] = sp.Float(1.0)
    for i, e in enumerate(s.drift):
        try:
            parse(e, symbols)
        except ExpressionError as exc:
            out.append((f"system.drift.{i}", str(exc)))
    for i, row in enumerate(s.input_matrix):
        for j, e in enumerate(row):
            try:
                parse(e, symbols)
            except ExpressionError as exc:
                out.append((f"system.input_matrix.{i}.{j}", str(exc)))
    return out


def check_consistency(spec: ConfigSpec, methods: list[str] | None = None) -> list[tuple[str, str]]:
    """Every cross-field problem of a schema-valid config, as (path, message).

    Parameters
    ----------
    spec : ConfigSpec
    methods : list of str, optional
        The methods that will run; method-dependent rules (VI needs an action grid
        and node commands, the lookahead tolerance, the PCP) follow these.
        Default: ``spec.methods``.
    """
    out: list[tuple[str, str]] = []
    run_methods = list(spec.methods if methods is None else methods)
    sim = spec.simulation
    ratio = sim.horizon / sim.dt
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        return [("simulation.horizon", f"horizon / dt must give at most {MAX_STEPS} steps; got {ratio:.3g}")]
    s = spec.system
    if isinstance(s, ExpressionSystemSpec):
        out = _check_expression_system(s)
        if out:
            return out
    if isinstance(s, LinearSpec):
        a, b = np.asarray(s.A, dtype=float), np.asarray(s.B, dtype=float)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            return [("system.A", "must be a square matrix")]
        if b.ndim != 2 or b.shape[0] != a.shape[0]:
            return [("system.B", f"must have {a.shape[0]} rows")]
        if len(s.u_lower) != b.shape[1] or len(s.u_upper) != b.shape[1]:
            out.append(("system.u_lower", f"u_lower and u_upper must have {b.shape[1]} entries"))
        elif np.any(np.asarray(s.u_lower) >= np.asarray(s.u_upper)):
            out.append(("system.u_upper", "must exceed u_lower"))
        if out:
            return out
    system = make_system(spec)
    n, m, p = system.n, system.m, system.p
    k = len(system.plan_dims)

    g = spec.grid
    if len(g.lower) != k or len(g.upper) != k:
        out.append(("grid.lower", f"grid needs {k} axes ({', '.join(system.state_names[i] for i in system.plan_dims)})"))
    elif np.any(np.asarray(g.upper) <= np.asarray(g.lower)):
        out.append(("grid.upper", "must exceed grid.lower on every axis"))
    if isinstance(g.nodes, list) and len(g.nodes) != k:
        out.append(("grid.nodes", f"must be one integer or {k} integers"))

    if spec.action_grid is not None:
        ag = spec.action_grid
        if isinstance(ag.nodes, list) and len(ag.nodes) != m:
            out.append(("action_grid.nodes", f"must be one integer or {m} integers"))
        for name in ("lower", "upper"):
            val = getattr(ag, name)
            if val is not None and len(val) != m:
                out.append((f"action_grid.{name}", f"must have {m} entries"))
    if "vi" in run_methods:
        if spec.action_grid is None:
            out.append(("action_grid", "required when methods include vi"))
        if k != n:
            out.append(("methods", "vi needs the grid to cover the whole state"))

    c = spec.cost
    if isinstance(c, ExpressionCostSpec):
        try:
            _make_cost(spec, system)
        except ExpressionError as exc:
            out.append(("cost", str(exc)))
    if isinstance(c, QuadraticCostSpec):
        for name, size in (("Q", k), ("R", m)):
            mat = _matrix(getattr(c, name))
            if mat.shape != (size, size):
                out.append((f"cost.{name}", f"must be {size}x{size} (or a diagonal of {size}), got shape {mat.shape}"))
            elif not np.allclose(mat, mat.T):
                out.append((f"cost.{name}", "must be symmetric"))
            elif np.linalg.eigvalsh(mat)[0] < 0:
                out.append((f"cost.{name}", "must be positive semi-definite"))

    if len(spec.simulation.initial_state) != n:
        out.append(("simulation.initial_state", f"must have {n} entries ({', '.join(system.state_names)})"))
    steps = spec.command.steps
    if steps[0].t != 0.0:
        out.append(("command.steps.0.t", "the first command step must start at t = 0"))
    for i in range(1, len(steps)):
        if steps[i].t <= steps[i - 1].t:
            out.append((f"command.steps.{i}.t", "command times must increase"))
    grid_ok = len(g.lower) == k and len(g.upper) == k
    for i, st in enumerate(steps):
        if len(st.value) != k:
            out.append((f"command.steps.{i}.value", f"must have {k} entries"))
        elif grid_ok:
            v = np.asarray(st.value)
            if np.any(v < np.asarray(g.lower)) or np.any(v > np.asarray(g.upper)):
                out.append((f"command.steps.{i}.value", "target lies outside the grid" + _periodic_hint(system, g, v)))

    if "vi" in run_methods and grid_ok and not out:
        grid = Grid.uniform(g.lower, g.upper, g.nodes)
        tol = spec.solver.lookahead.reach_tol
        for i, st in enumerate(steps):
            z = np.asarray(st.value, dtype=float)
            nearest = grid.nearest_node(z)
            if np.linalg.norm(nearest - z) > max(tol, 1e-9):
                out.append((
                    f"command.steps.{i}.value",
                    "vi needs every command to be a grid node (V is pinned to 0 there, Section 2); "
                    f"the nearest node is {np.round(nearest, 6).tolist()}",
                ))

    pcp = spec.pcp
    reach = spec.solver.lookahead.reach_tol
    if "id-vi" in run_methods and grid_ok and (not isinstance(g.nodes, list) or len(g.nodes) == k):
        spacing = float(np.min((np.asarray(g.upper) - np.asarray(g.lower)) / (np.asarray(g.nodes) - 1)))
        if reach >= spacing / 2:
            out.append((
                "solver.lookahead.reach_tol",
                f"must be below half the grid spacing ({spacing / 2:.4g}); otherwise neighbouring "
                "candidates count as reached without moving",
            ))
    if "id-vmc-vi" in run_methods:
        out += _check_pcp_reach_tol(spec, system, k)
        if pcp.v_max < 1.0:
            out.append(("pcp.v_max", "must be >= 1 so that v = 1 (the target) is a PCP node"))
        else:
            step = pcp.v_max / (pcp.nodes - 1)
            j = round(1.0 / step)
            if abs(j * step - 1.0) > 1e-9:
                out.append((
                    "pcp.v_max",
                    f"v = 1 (the target) must be a PCP node; with {pcp.nodes} nodes on [0, {pcp.v_max}] the spacing is "
                    f"{step:.6g}; choose v_max = (nodes - 1) / j for an integer j",
                ))

    ref = spec.reference
    if ref.rule == "point" and (ref.point is None or len(ref.point) != k):
        out.append(("reference.point", f"rule 'point' needs a point with {k} entries"))
    if ref.rule == "tangent_to_obstacle":
        if ref.obstacle is None or ref.obstacle >= len(spec.constraints.obstacles):
            out.append(("reference.obstacle", "must index an entry of constraints.obstacles"))
        if k != 2:
            out.append(("reference.rule", "tangent_to_obstacle needs a 2-D planning space"))

    for i, ob in enumerate(spec.constraints.obstacles):
        if any(d < 0 or d >= n for d in ob.dims):
            out.append((f"constraints.obstacles.{i}.dims", f"must index state components 0..{n - 1}"))
            continue
        x0 = np.asarray(spec.simulation.initial_state, dtype=float)
        if len(x0) == n and np.hypot(*(x0[list(ob.dims)] - np.asarray(ob.center))) < ob.radius:
            out.append((f"constraints.obstacles.{i}", "covers the initial state"))
        plan = list(system.plan_dims)
        if all(d in plan for d in ob.dims):
            for j, st in enumerate(steps):
                if len(st.value) == k:
                    pt = np.asarray(st.value)[[plan.index(d) for d in ob.dims]]
                    if np.hypot(*(pt - np.asarray(ob.center))) < ob.radius:
                        out.append((f"constraints.obstacles.{i}", f"covers the target of command step {j}"))
    out += _check_waypoints_and_error_dims(spec, system, run_methods)
    sb = spec.constraints.state_bounds
    if sb is not None:
        if not (len(sb.lower) == len(sb.upper) == len(sb.dims)):
            out.append(("constraints.state_bounds", "lower, upper and dims must have equal lengths"))
        elif np.any(np.asarray(sb.upper) <= np.asarray(sb.lower)):
            out.append(("constraints.state_bounds.upper", "must exceed lower"))
        for i, d in enumerate(sb.dims):
            if not 0 <= d < n:
                out.append((f"constraints.state_bounds.dims.{i}", f"must index a state component 0..{n - 1}, got {d}"))
        if len(set(sb.dims)) != len(sb.dims):
            out.append(("constraints.state_bounds.dims", "names a state component twice"))

    ad = spec.adaptation
    if p:
        for name in ("true_values", "initial_estimate"):
            if len(getattr(ad, name)) != p:
                out.append((f"adaptation.{name}", f"must have {p} entries ({', '.join(system.param_names)})"))
        alpha = np.asarray(ad.step_size, dtype=float)
        if alpha.ndim == 1 and alpha.shape != (p,):
            out.append(("adaptation.step_size", f"must be a scalar, {p} entries or a {p}x{p} matrix"))
        if alpha.ndim == 2 and alpha.shape != (p, p):
            out.append(("adaptation.step_size", f"must be a scalar, {p} entries or a {p}x{p} matrix"))
        if np.any(alpha < 0) if alpha.ndim < 2 else False:
            out.append(("adaptation.step_size", "must be >= 0"))
        for name in ("lower", "upper"):
            val = getattr(ad, name)
            if val is not None and len(val) != p:
                out.append((f"adaptation.{name}", f"must have {p} entries"))
        if len(ad.true_values) == p:
            ok, why = system.params_admissible(np.asarray(ad.true_values, dtype=float))
            if not ok:
                out.append(("adaptation.true_values", why))
        if len(ad.initial_estimate) == p:
            ok, why = system.params_admissible(np.asarray(ad.initial_estimate, dtype=float))
            if not ok:
                out.append(("adaptation.initial_estimate", why))
        out += _check_estimate_bounds(ad, system.param_names, p)
    elif ad.true_values or ad.initial_estimate:
        out.append(("adaptation", f"system {spec.system.kind} has no uncertain parameters"))
    if isinstance(c, ExpressionCostSpec) and not any(path == "cost" for path, _ in out) and grid_ok:
        out += _check_cost_sign(spec, system, k)
    if not out:
        out += _check_baselines(spec, system, run_methods)
    if not out:
        out += _check_id_law(spec, system, run_methods)
    return out


ID_METHODS = ("id-vi", "id-vmc-vi")


def id_law_diagnosis(spec: ConfigSpec, system: ControlAffineSystem):
    """Rank of G and the controllability index at sampled grid nodes, the initial state and the commands.

    At the initial estimate of the parameters. None for systems with a hand-written law toward planning
    coordinates smaller than the state (``skid_steer``): the diagnosis is about planning the whole state.
    """
    from vmcdp_cli.model.multistep import diagnose, sample_states

    if len(system.plan_dims) != system.n:
        return None
    grid = Grid.uniform(spec.grid.lower, spec.grid.upper, spec.grid.nodes)
    extra = np.vstack([np.asarray(spec.simulation.initial_state, float)[None]]
                      + [np.asarray(st.value, float)[None] for st in spec.command.steps]
                      + [np.asarray(wp, float)[None] for wp in spec.command.waypoints
                         if len(wp) == system.n])  # fmt: skip
    theta = np.asarray(spec.adaptation.initial_estimate if system.p else [], dtype=float)
    # G's rank at sampled nodes and the operating points; the index at the operating points, about their
    # steady controls (issue 24: a quadrotor is controllable at hover, not at zero thrust)
    return diagnose(system, sample_states(grid, np.zeros((0, system.n))), theta, operating=extra)


def resolve_id_steps(spec: ConfigSpec, diagnosis) -> int:
    """The r the ID law uses: ``solver.id_steps``, with ``auto`` as 1 where G has rank n, else the index."""
    setting = spec.solver.id_steps
    if setting != "auto":
        return int(setting)
    if diagnosis is None or diagnosis.invertible or diagnosis.index is None:
        return 1
    return int(diagnosis.index)


def _check_id_law(spec: ConfigSpec, system: ControlAffineSystem, methods: list[str]) -> list[tuple[str, str]]:
    """Whether the ID law can reach arbitrary nearby states (issue 10): errors, and a warning for ``id_steps: 1``."""
    setting = spec.solver.id_steps
    multi_ok = isinstance(system, (ExpressionSystem, LinearSystem))
    if setting != "auto" and setting > 1 and not multi_ok:
        return [("solver.id_steps", f"the multi-step law is available for expression and linear systems; "
                 f"{spec.system.kind} has its own one-step law (use 1 or auto)")]  # fmt: skip
    if not any(m in ID_METHODS for m in methods) or not multi_ok:
        return []
    diag = id_law_diagnosis(spec, system)
    if diag is None or diag.invertible:
        return []
    r = resolve_id_steps(spec, diag)
    paper = (f"G has rank {diag.min_rank_g} < n = {diag.n} at some of {diag.samples} sampled states, so the "
             "one-step inverse-dynamics law the paper assumes (eq. 7) cannot reach arbitrary nearby states")  # fmt: skip
    where = (f"the {diag.operating_points} operating point(s) (the initial state and the commands, each with the "
             "steady control that holds it)")  # fmt: skip
    others = _accepting_methods(spec, system)
    if setting == "auto" and diag.index is None:
        # a warning, not an error: a state the cost does not track (a clock) may well be uncontrollable
        warnings.warn(
            f"solver.id_steps: {paper}, and no r <= {diag.max_r} makes the r-step input Jacobian rank {diag.n} at "
            f"{where}: the system is not controllable in that sense, so auto keeps the one-step law; "
            "states-to-reach that move an uncontrollable component are never reached"
            + (f"; use {_or(others)} if the cost tracks one" if others else ""),
            ConfigWarning,
            stacklevel=2,
        )
        return []
    if r == 1:
        options = ([f"solver.id_steps: auto (r = {diag.index}), the controllability index at {where}"]
                   if diag.index and setting != "auto" else [])  # fmt: skip
        options += others + ["a built-in system's planning coordinates"]
        warnings.warn(
            f"solver.id_steps: {paper}: ID-VI and ID-VMC-VI will find few or no reachable states-to-reach "
            f"(infeasible, non-converged steps); use {_or(options)}",
            ConfigWarning,
            stacklevel=2,
        )  # fmt: skip
    elif diag.index is None or r < diag.index:
        options = (["solver.id_steps: auto"] if setting != "auto" else []) + others
        warnings.warn(
            f"solver.id_steps: the {r}-step input Jacobian has rank < n = {diag.n} at {where}, so the "
            f"{r}-step law cannot reach arbitrary nearby states either" + (f"; use {_or(options)}" if options else ""),
            ConfigWarning,
            stacklevel=2,
        )
    return []


def _or(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _accepting_methods(spec: ConfigSpec, system: ControlAffineSystem) -> list[str]:
    """The methods outside the ID pair that accept this problem (VI always; LQR and NMPC only where their own
    check passes: LQR refuses minimum time, NMPC needs CasADi), for the advice of a warning (issue 24)."""
    cost = _make_cost(spec, system)
    return ["vi"] + [m for m in ("lqr", "nmpc") if method_unavailable(m, system, cost, None) is None]


def _check_baselines(spec: ConfigSpec, system: ControlAffineSystem, methods: list[str]) -> list[tuple[str, str]]:
    """The baselines that will run (lqr, nmpc, ...) apply to this problem and their packages are installed."""
    out: list[tuple[str, str]] = _check_nmpc_solvers(spec, methods)
    if out or not any(m in BASELINE_NAMES for m in methods):
        return out
    cost = _make_cost(spec, system)
    for i, method in enumerate(methods):
        why = method_unavailable(method, system, cost, None)
        if why:
            out.append((f"methods.{i}", why))
        elif nmpc_solver_of(method, spec.nmpc.solver):
            out += _nmpc_plugin_problems(spec, method, i)
    return out


def _check_nmpc_solvers(spec: ConfigSpec, methods: list[str]) -> list[tuple[str, str]]:
    """``nmpc.qp_solver`` only where the real-time iteration runs; no NMPC solver twice in one run."""
    nm = spec.nmpc
    every = list(dict.fromkeys([*spec.methods, *methods]))  # the config's own list and what this command runs
    used = {nmpc_solver_of(m, nm.solver) for m in every} - {None}
    out: list[tuple[str, str]] = []
    if nm.qp_solver is not None and "sqp_rti" not in used:
        out.append(("nmpc.qp_solver", f"only the real-time iteration solves QPs, and no method here runs it "
                    f"(nmpc.solver is {nm.solver}); set nmpc.solver: sqp_rti or run nmpc-rti, or drop qp_solver"))
    seen: dict[str, str] = {}
    for i, m in enumerate(methods):
        solver = nmpc_solver_of(m, nm.solver)
        if solver is None:
            continue
        if solver in seen:
            out.append((f"methods.{i}", f"{m} runs {solver}, as {seen[solver]} already does (nmpc.solver is "
                        f"{nm.solver}): the same planner twice; keep one of them"))
        seen.setdefault(solver, m)
    return out


def _nmpc_plugin_problems(spec: ConfigSpec, method: str, index: int) -> list[tuple[str, str]]:
    """The CasADi plugins the NMPC ``method`` needs are in this CasADi build (field paths of what to change)."""
    from vmcdp_cli.planning.baselines.nmpc import missing_casadi_plugins

    solver = nmpc_solver_of(method, spec.nmpc.solver)
    qp = spec.nmpc.qp_solver or QP_SOLVERS[0]
    out = []
    for kind, why in missing_casadi_plugins(solver, qp):
        if kind == "qp":
            out.append(("nmpc.qp_solver", f"{method}: {why}"))
        else:
            out.append(("nmpc.solver" if method_row(method).nmpc_solver == "config" else f"methods.{index}", why))
    return out


def _periodic_hint(system: ControlAffineSystem, g, value: np.ndarray) -> str:
    """For a point outside a periodic angle axis of the grid: the same point given within the grid's turn."""
    from vmcdp_cli.model.grid import FULL_TURN_TOL
    from vmcdp_cli.model.tracking import plan_angles

    lower, upper = np.asarray(g.lower, dtype=float), np.asarray(g.upper, dtype=float)
    axes = [a for a in plan_angles(system) if abs(upper[a] - lower[a] - 2 * np.pi) <= FULL_TURN_TOL]
    if not axes:
        return ""
    inside = np.array(value, dtype=float)
    for a in axes:
        inside[a] = lower[a] + np.mod(value[a] - lower[a], 2 * np.pi)
    if np.any(inside < lower) or np.any(inside > upper):
        return ""
    names = ", ".join(system.state_names[system.plan_dims[a]] for a in axes)
    return (f"; {names} is a periodic angle of the grid: give it within [lower, upper], here "
            f"{np.round(inside, 9).tolist()}")


def _check_waypoints_and_error_dims(
    spec: ConfigSpec, system: ControlAffineSystem, methods: list[str]
) -> list[tuple[str, str]]:
    """``command.waypoints`` (length, inside the grid, a grid node for vi, not inside an obstacle)
    and ``simulation.error_dims`` (valid, distinct planning-coordinate indices)."""
    out: list[tuple[str, str]] = []
    k = len(system.plan_dims)
    plan = list(system.plan_dims)
    g = spec.grid
    grid_ok = len(g.lower) == k and len(g.upper) == k and np.all(np.asarray(g.upper) > np.asarray(g.lower))
    grid_ok = grid_ok and (not isinstance(g.nodes, list) or len(g.nodes) == k)
    for i, wp in enumerate(spec.command.waypoints):
        path = f"command.waypoints.{i}"
        if len(wp) != k:
            out.append((path, f"must have {k} entries (planning coordinates)"))
            continue
        z = np.asarray(wp, dtype=float)
        if grid_ok:
            if np.any(z < np.asarray(g.lower)) or np.any(z > np.asarray(g.upper)):
                out.append((path, "waypoint lies outside the grid" + _periodic_hint(system, g, z)))
                continue
            if "vi" in methods:
                nearest = Grid.uniform(g.lower, g.upper, g.nodes).nearest_node(z)
                if np.linalg.norm(nearest - z) > max(spec.solver.lookahead.reach_tol, 1e-9):
                    out.append((path, f"vi needs every waypoint to be a grid node; the nearest node is "
                                      f"{np.round(nearest, 6).tolist()}"))  # fmt: skip
        for j, ob in enumerate(spec.constraints.obstacles):
            if all(d in plan for d in ob.dims):
                pt = z[[plan.index(d) for d in ob.dims]]
                if np.hypot(*(pt - np.asarray(ob.center))) < ob.radius:
                    out.append((path, f"waypoint lies inside constraints.obstacles.{j}"))
    dims = spec.simulation.error_dims
    if dims is not None:
        if not dims:
            out.append(("simulation.error_dims", "must name at least one component"))
        elif any(d < 0 or d >= k for d in dims):
            out.append(("simulation.error_dims", f"must index the command's components 0..{k - 1}"))
        elif len(set(dims)) != len(dims):
            out.append(("simulation.error_dims", "must not repeat a component"))
    return out


def _check_estimate_bounds(ad: AdaptationSpec, names, p: int) -> list[tuple[str, str]]:
    """adaptation.lower < upper, and the initial estimate inside [lower, upper] (issue 19 item 5)."""
    if (ad.lower is not None and len(ad.lower) != p) or (ad.upper is not None and len(ad.upper) != p):
        return []
    lo = np.full(p, -np.inf) if ad.lower is None else np.asarray(ad.lower, dtype=float)
    hi = np.full(p, np.inf) if ad.upper is None else np.asarray(ad.upper, dtype=float)
    out = [(f"adaptation.upper.{i}", f"must exceed adaptation.lower.{i} ({names[i]})") for i in np.flatnonzero(hi <= lo)]
    if out or len(ad.initial_estimate) != p:
        return out
    theta0 = np.asarray(ad.initial_estimate, dtype=float)
    for i in np.flatnonzero((theta0 < lo) | (theta0 > hi)):
        out.append((
            f"adaptation.initial_estimate.{i}",
            f"{names[i]} = {theta0[i]:g} lies outside [adaptation.lower, adaptation.upper] = [{lo[i]:g}, {hi[i]:g}]",
        ))
    return out


def _check_pcp_reach_tol(spec: ConfigSpec, system: ControlAffineSystem, k: int) -> list[tuple[str, str]]:
    """ID-VMC-VI: reach_tol below half the spacing of neighbouring PCP candidates along the VMC line.

    The candidates are ``z_ref + v (z_d - z_ref)`` with ``v`` on the PCP, so their spacing
    is ``v_max / (nodes - 1) * |z_d - z_ref|``. The line starts at the fixed reference point
    (rule ``point``, or the tangent point of ``tangent_to_obstacle``) or, for ``current_state``,
    where the state is when the command step begins: the initial state for step 0, the previous
    command after.
    """
    steps = spec.command.steps
    if any(len(st.value) != k for st in steps) or len(spec.simulation.initial_state) != system.n:
        return []
    ref = spec.reference
    dv = spec.pcp.v_max / (spec.pcp.nodes - 1)
    starts: list[np.ndarray]
    if ref.rule == "point":
        if ref.point is None or len(ref.point) != k:
            return []
        starts = [np.asarray(ref.point, dtype=float)] * len(steps)
    elif ref.rule == "tangent_to_obstacle":
        obstacles = spec.constraints.obstacles
        if ref.obstacle is None or ref.obstacle >= len(obstacles) or k != 2:
            return []
        ob = obstacles[ref.obstacle]
        target = np.asarray(steps[-1].value, dtype=float)
        try:
            point = tangent_to_obstacle(target, np.asarray(ob.center), ob.radius, ref.line_dim, ref.line_value, ref.side)
        except ValueError:
            return []  # reported by build_scenario
        starts = [np.asarray(point, dtype=float)] * len(steps)
    else:
        x0 = system.project(np.asarray(spec.simulation.initial_state, dtype=float))
        starts = [x0] + [np.asarray(st.value, dtype=float) for st in steps[:-1]]
    lengths = [float(np.linalg.norm(np.asarray(st.value, dtype=float) - z0)) for st, z0 in zip(steps, starts)]
    lengths = [d for d in lengths if d > 0]
    if not lengths:
        return []
    spacing = dv * min(lengths)
    tol = spec.solver.lookahead.reach_tol
    if tol >= spacing / 2:
        return [(
            "solver.lookahead.reach_tol",
            f"must be below half the PCP candidate spacing along the VMC line ({spacing / 2:.4g} = "
            f"pcp.v_max / (pcp.nodes - 1) x {min(lengths):.4g} / 2); otherwise neighbouring candidates "
            "count as reached without moving",
        )]
    return []


#: Most state samples at which the sign of an expression cost is checked.
_COST_SIGN_STATE_SAMPLES = 200_000


def _lengths_fit(nodes, lower, upper, k: int) -> bool:
    """A grid of ``k`` axes can be built: ``nodes`` is one integer or ``k``, ``lower``/``upper`` have ``k`` entries."""
    return (isinstance(nodes, int) or len(nodes) == k) and len(lower) == k and len(upper) == k


def _check_cost_sign(spec: ConfigSpec, system: ControlAffineSystem, k: int) -> list[tuple[str, str]]:
    """Refuse an expression cost that is negative at a grid node or control sample (issue 19 item 10).

    The lookahead's pruning bound and the value iteration's stopping rule assume
    ``l >= 0``. ``l = l_x(x, z_d) + l_u(u)`` is separable, so its minimum over the
    samples is ``min l_x + min l_u``: ``l_x`` at every grid node (at most
    :data:`_COST_SIGN_STATE_SAMPLES`, else a seeded uniform sample of nodes) for each
    command, ``l_u`` at the action-grid nodes or, without an action grid, the corners,
    centre and 64 seeded samples of the control box. A grid or action grid of the wrong
    length is skipped here (the length checks report it, naming ``grid.nodes`` or
    ``action_grid.nodes``); the control box stands in for an action grid that cannot be built.
    """
    try:
        cost = _make_cost(spec, system)
    except (ExpressionError, ValueError):
        return []
    g = spec.grid
    if not _lengths_fit(g.nodes, g.lower, g.upper, k):
        return []
    grid = Grid.uniform(g.lower, g.upper, g.nodes)
    x0 = np.asarray(spec.simulation.initial_state, dtype=float)
    if len(x0) != system.n:
        return []
    rng = np.random.default_rng(0)
    size = math.prod(grid.nodes)
    if size <= _COST_SIGN_STATE_SAMPLES:
        z = np.stack(np.meshgrid(*grid.axes, indexing="ij"), axis=-1).reshape(-1, k)
    else:
        z = grid.lower + rng.random((_COST_SIGN_STATE_SAMPLES, k)) * (grid.upper - grid.lower)
    x = np.repeat(x0[None], len(z), axis=0)
    x[:, list(system.plan_dims)] = z
    lo, hi = np.asarray(system.u_lower, dtype=float), np.asarray(system.u_upper, dtype=float)
    ag = spec.action_grid
    a_lo, a_hi = (None, None) if ag is None else (lo if ag.lower is None else ag.lower, hi if ag.upper is None else ag.upper)
    if (
        ag is not None
        and _lengths_fit(ag.nodes, a_lo, a_hi, system.m)
        and math.prod([ag.nodes] * system.m if isinstance(ag.nodes, int) else ag.nodes) <= _COST_SIGN_STATE_SAMPLES
    ):
        a = Grid.uniform(a_lo, a_hi, ag.nodes)
        u = np.stack(np.meshgrid(*a.axes, indexing="ij"), axis=-1).reshape(-1, system.m)
    else:
        corners = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(system.m, -1).T
        u = np.vstack([corners[: 2**10], (lo + hi)[None] / 2, lo + rng.random((64, system.m)) * (hi - lo)])
    why = "vmcdp needs a stage cost >= 0 (the lookahead pruning and the stopping rule assume it)"
    with np.errstate(all="ignore"):
        lu = np.broadcast_to(np.asarray(cost.control_part(u), dtype=float), (len(u),))
        ju = int(np.nanargmin(lu)) if np.isfinite(lu).any() else 0
        for i, st in enumerate(spec.command.steps):
            lx = np.broadcast_to(np.asarray(cost.state_part(x, np.asarray(st.value, dtype=float)), dtype=float), (len(x),))
            jx = int(np.nanargmin(lx)) if np.isfinite(lx).any() else 0
            if lx[jx] + lu[ju] < 0:
                field = "cost.state" if lx[jx] < 0 else "cost.control"
                return [(field, f"the stage cost is negative ({lx[jx] + lu[ju]:.4g}) at the grid point "
                         f"{np.round(z[jx], 6).tolist()} with u = {np.round(u[ju], 6).tolist()} for command step {i}; "
                         + why)]  # fmt: skip
    return []


# ------------------------------------------------------------ building
def _make_cost(spec: ConfigSpec, system: ControlAffineSystem):
    c = spec.cost
    k = len(system.plan_dims)
    angles = plan_angles(system)  # wrapped in the cost (issue 19)
    if isinstance(c, QuadraticCostSpec):
        return QuadraticTrackingCost(_matrix(c.Q), _matrix(c.R), system.dt, system.plan_dims, angle_plan=angles)
    if isinstance(c, ExpressionCostSpec):
        consts = spec.system.constants if isinstance(spec.system, ExpressionSystemSpec) else {}
        return ExpressionCost(
            c.state, c.control, system.dt, system.plan_dims, system.state_names, system.control_names, consts,
            angle_plan=angles,
        )
    return MinimumTimeCost(system.dt, system.plan_dims)


def build_scenario(spec: ConfigSpec) -> Scenario:
    """Turn a validated config into numerical objects."""
    system = make_system(spec)
    if spec.solver.id_steps != "auto" or isinstance(system, (ExpressionSystem, LinearSystem)):
        steps = resolve_id_steps(spec, None if spec.solver.id_steps != "auto" else id_law_diagnosis(spec, system))
        if steps != 1:
            if isinstance(system, ExpressionSystem):
                system.set_id_steps(steps)
            else:
                system.id_steps = steps
    cost = _make_cost(spec, system)
    items: list = [
        CircleObstacle(tuple(o.center), o.radius, tuple(o.dims), o.name or f"O{i + 1}")
        for i, o in enumerate(spec.constraints.obstacles)
    ]
    if spec.constraints.state_bounds is not None:
        sb = spec.constraints.state_bounds
        items.append(StateBox(tuple(sb.lower), tuple(sb.upper), tuple(sb.dims)))
    constraints = ConstraintSet(tuple(items))
    grid = Grid.uniform(spec.grid.lower, spec.grid.upper, spec.grid.nodes, angles=plan_angles(system))
    action_grid = None
    if spec.action_grid is not None:
        ag = spec.action_grid
        lo = system.u_lower if ag.lower is None else ag.lower
        hi = system.u_upper if ag.upper is None else ag.upper
        action_grid = Grid.uniform(lo, hi, ag.nodes)
    ref_point = None
    ref = spec.reference
    if ref.rule == "point":
        ref_point = np.asarray(ref.point, dtype=float)
    elif ref.rule == "tangent_to_obstacle":
        ob = spec.constraints.obstacles[ref.obstacle]
        target = np.asarray(spec.command.steps[-1].value, dtype=float)
        try:
            ref_point = tangent_to_obstacle(target, np.asarray(ob.center), ob.radius, ref.line_dim, ref.line_value, ref.side)
        except ValueError as exc:
            raise ConfigError.single("reference", str(exc)) from None
    plan = list(system.plan_dims)
    plan_obstacles = tuple(
        CircleObstacle(o.center, o.radius, tuple(plan.index(d) for d in o.dims), o.name)
        for o in items
        if isinstance(o, CircleObstacle) and all(d in plan for d in o.dims)
    )  # the obstacles in planning coordinates, for the VMC line
    rule = ReferenceRule(
        "current_state" if ref.rule == "current_state" else "point",
        None if ref.rule == "current_state" else ref_point,
        obstacles=plan_obstacles,
        keep_clear=ref.keep_clear,
        margin=ref.margin,
        angles=plan_angles(system),
    )
    sv = spec.solver
    settings = SolverSettings(
        tol=sv.tol,
        max_sweeps=sv.max_sweeps,
        warm_start=sv.warm_start,
        penalty=sv.penalty,
        lookahead_max_steps=sv.lookahead.max_steps,
        reach_tol=sv.lookahead.reach_tol,
        lookahead_prune=sv.lookahead.prune,
        chunk_bytes=int(sv.chunk_mib * 2**20),
        backend=sv.backend,
        vi_scheme=sv.vi.scheme,
        vi_evaluation_sweeps=sv.vi.evaluation_sweeps,
    )
    nm = spec.nmpc
    nmpc = NMPCSettings(nm.horizon, nm.terminal_weight, nm.max_iter, nm.tol, nm.constraint_tol, nm.obstacle_margin,
                        nm.solver, nm.qp_solver or QP_SOLVERS[0])  # fmt: skip
    problem = Problem(
        system, cost, constraints, grid, action_grid, spec.pcp.nodes, spec.pcp.v_max, rule, settings, nmpc
    )  # fmt: skip
    ad = spec.adaptation
    p = system.p
    rule_ad = AdaptationRule(
        np.asarray(ad.step_size, dtype=float),
        None if ad.lower is None else np.asarray(ad.lower, dtype=float),
        None if ad.upper is None else np.asarray(ad.upper, dtype=float),
        enabled=ad.enabled and p > 0,
        derivative=ad.derivative,
    )
    theta_true = np.asarray(ad.true_values if p else [], dtype=float)
    theta0 = np.asarray(ad.initial_estimate if p else [], dtype=float)
    sim = spec.simulation
    ratio = sim.horizon / sim.dt
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        raise ConfigError.single("simulation.horizon", f"horizon / dt must give at most {MAX_STEPS} steps")
    steps = int(round(ratio))
    return Scenario(
        name=spec.name,
        paper_reference=spec.paper_reference,
        methods=tuple(spec.methods),
        config=spec.model_dump(mode="json"),
        problem=problem,
        theta_true=theta_true,
        theta_initial=theta0,
        adaptation=rule_ad,
        command_times=np.asarray([s.t for s in spec.command.steps]),
        command_values=np.asarray([s.value for s in spec.command.steps], dtype=float),
        initial_state=np.asarray(sim.initial_state, dtype=float),
        steps=max(steps, 1),
        reference_point=ref_point,
        waypoints=np.asarray(spec.command.waypoints, dtype=float).reshape(-1, len(system.plan_dims)),
        error_dims=tuple(sim.error_dims) if sim.error_dims is not None else cost_tracked_dims(cost, len(system.plan_dims)),
        simulation=SimulationSettings(sim.target_tol, sim.stop_at_target, sim.max_off_grid_steps),
        max_consecutive_rejections=ad.max_consecutive_rejections,
    )


def dump_config(spec: ConfigSpec) -> str:
    """The resolved config as YAML text."""
    return yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False)


def config_dict(spec: ConfigSpec) -> dict[str, Any]:
    return spec.model_dump(mode="json")
