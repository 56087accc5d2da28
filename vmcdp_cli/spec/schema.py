"""The YAML problem spec's schema: the pydantic models of every section, their limits and method names.

A config is validated against :class:`ConfigSpec` (:func:`vmcdp_cli.spec.load.parse_config`); the
rules that relate fields to each other live in :mod:`vmcdp_cli.spec.checks`, the numerical objects
built from a valid spec in :mod:`vmcdp_cli.spec.build`. Infinite and NaN numbers are refused in every
field, and unknown fields are errors.
"""

from __future__ import annotations

import warnings
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from vmcdp_cli.errors import ConfigWarning
from vmcdp_cli.methods import NMPC_SOLVERS, QP_SOLVERS
from vmcdp_cli.model.problem import NMPCSettings
from vmcdp_cli.planning import METHODS
from vmcdp_cli.spec.inputs import MAX_YAML_BYTES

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


#: How a continuous-time model becomes the discrete one every planner takes (issue 27; docs/method.md).
Discretization = Literal["euler", "semi_implicit", "zoh", "rk4"]
_TIME_DESCRIPTION = (
    "discrete: the model is the step x+ = F + G u; continuous: it is xdot = f + g u, discretised with "
    "system.discretization before the system is built"
)


class LinearSpec(Strict):
    """``x+ = A x + B u`` (or ``xdot = A x + B u`` with ``time: continuous``) with a control box; no uncertain
    parameters."""

    kind: Literal["linear"]
    A: list[list[float]]
    B: list[list[float]]
    u_lower: list[float]
    u_upper: list[float]
    time: Literal["discrete", "continuous"] = Field("discrete", description=_TIME_DESCRIPTION)
    discretization: Discretization | None = Field(None, description="euler, zoh or rk4 (time: continuous only)")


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
    time: Literal["discrete", "continuous"] = Field("discrete", description=_TIME_DESCRIPTION)
    discretization: Discretization | None = Field(
        None,
        description="euler, semi_implicit (velocities first, then the other states with the new velocities), zoh "
        "(linear systems, exact) or rk4 (where it stays control-affine); time: continuous only",
    )
    velocities: list[str] = Field([], description="The velocity states of discretization: semi_implicit")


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


class ModelPlantSpec(Strict):
    """The closed loop steps the config's own system with ``adaptation.true_values`` (the default)."""

    kind: Literal["model"] = "model"


class GymnasiumPlantSpec(Strict):
    """A gymnasium environment as the plant (issue 27): episodes seeded ``seed + i``, observed through
    ``observation`` (one expression per state over ``obs0 ... obsK``), driven through ``action``."""

    kind: Literal["gymnasium"]
    id: str = Field(min_length=1, max_length=200, description="The environment id, e.g. Pendulum-v1")
    make_kwargs: dict[str, float | int | bool | str] = Field({}, description="Keyword arguments of gymnasium.make")
    episodes: int = Field(1, ge=1, le=1_000_000)
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Episode i resets with seed + i")
    max_episode_steps: int | None = Field(None, ge=1, le=MAX_STEPS, description="gymnasium.make's time limit")
    observation: list[str | float] = Field(min_length=1, description="The state from the observation: one "
                                           "expression per state over obs0 ... obsK")  # fmt: skip
    action: list[str | float] | None = Field(
        None, description="The action from the control: one expression per action entry over the control names "
        "(default: the controls in order)",
    )
    solved_return: float | None = Field(
        None, description="An episode is solved when its return reaches this (default: the environment's "
        "reward_threshold, when it has one)",
    )
    trajectory_episodes: int | None = Field(
        None, ge=1, le=1_000_000, description="trajectory.csv keeps the per-step rows of each method's first N "
        "episodes (default: every episode); episodes.csv and summary.csv count every episode",
    )


PlantSpec = Annotated[Union[ModelPlantSpec, GymnasiumPlantSpec], Field(discriminator="kind")]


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
    plant: PlantSpec = ModelPlantSpec()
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
