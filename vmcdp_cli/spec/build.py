"""Building the numbers from a valid spec: the system (once, with its ID law resolved), the cost, the scenario.

:func:`build_system` resolves ``solver.id_steps`` on the system's dynamics before constructing the
system, and constructs it once; :func:`vmcdp_cli.spec.load.check_and_build` hands that one object to the
cross-field checks and to :func:`build_scenario`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import yaml

from vmcdp_cli.control.scenario import Scenario, SimulationSettings
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.expr.expressions import ExpressionError
from vmcdp_cli.methods import QP_SOLVERS
from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.model.constraints import CircleObstacle, ConstraintSet, StateBox
from vmcdp_cli.model.costs import ExpressionCost, MinimumTimeCost, QuadraticTrackingCost
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.plant import GymPlantSettings
from vmcdp_cli.model.problem import NMPCSettings, Problem, SolverSettings
from vmcdp_cli.model.reference import ReferenceRule, tangent_to_obstacle
from vmcdp_cli.model.systems import LinearSystem, SkidSteer, UAVRates
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.model.systems.continuous import DiscretizationError, discretize_linear
from vmcdp_cli.model.systems.expression import ExpressionSystem
from vmcdp_cli.model.systems.expression_dynamics import ExpressionDynamics
from vmcdp_cli.model.systems.linear import LinearDynamics
from vmcdp_cli.model.tracking import cost_tracked_dims, plan_angles
from vmcdp_cli.spec.id_steps import system_id_steps
from vmcdp_cli.spec.schema import (
    MAX_STEPS,
    ConfigSpec,
    ExpressionCostSpec,
    ExpressionSystemSpec,
    LinearSpec,
    QuadraticCostSpec,
    SkidSteerSpec,
    UAVRatesSpec,
)


# ---------------------------------------------------------------- the system
def cost_matrix(value) -> np.ndarray:
    """A cost weight given as a matrix or as its diagonal, as a matrix."""
    a = np.asarray(value, dtype=float)
    return np.diag(a) if a.ndim == 1 else a


def make_dynamics(spec: ConfigSpec) -> ExpressionDynamics | LinearDynamics | None:
    """The F and G of an expression or linear system before the system exists; None for a built-in.

    A continuous-time model (``system.time: continuous``) is made discrete here, before any system exists
    (:mod:`vmcdp_cli.model.systems.continuous`): the planners, the Jacobians, codegen and the baselines all
    take the discrete F and G.

    Raises
    ------
    ConfigError
        ``system``: an expression that does not parse or has an undefined parameter derivative;
        ``system.discretization``: a scheme that would not stay control-affine (or zoh of a nonlinear model).
    """
    s = spec.system
    scheme = getattr(s, "discretization", None) if getattr(s, "time", "discrete") == "continuous" else None
    if isinstance(s, ExpressionSystemSpec):
        try:
            return ExpressionDynamics(s.states, s.controls, s.parameters, s.constants, s.drift, s.input_matrix,
                                      s.u_lower, s.u_upper, spec.simulation.dt, s.angles, scheme,
                                      s.velocities)  # fmt: skip
        except DiscretizationError as exc:
            raise ConfigError.single("system.discretization", str(exc)) from None
        except ExpressionError as exc:
            raise ConfigError.single("system", str(exc)) from None
    if isinstance(s, LinearSpec):
        a, b = s.A, s.B
        if scheme is not None:
            try:
                a, b = discretize_linear(s.A, s.B, spec.simulation.dt, scheme)
            except DiscretizationError as exc:
                raise ConfigError.single("system.discretization", str(exc)) from None
        return LinearDynamics(a, b, s.u_lower, s.u_upper)
    return None


def make_system(
    spec: ConfigSpec, id_steps: int, dynamics: ExpressionDynamics | LinearDynamics | None = None
) -> ControlAffineSystem:
    """Construct the system of ``spec`` with the ID law's ``id_steps`` (resolved: an integer).

    Parameters
    ----------
    spec : ConfigSpec
    id_steps : int
        Steps r of the ID law; a built-in system has only its one-step law (1).
    dynamics : ExpressionDynamics or LinearDynamics, optional
        The dynamics :func:`make_dynamics` gave for ``spec`` (an expression system is then not parsed again).
    """
    s, dt = spec.system, spec.simulation.dt
    sat = spec.solver.saturation
    if isinstance(s, (UAVRatesSpec, SkidSteerSpec)) and id_steps != 1:
        raise ConfigError.single("solver.id_steps", f"the multi-step law is available for expression and linear "
                                 f"systems; {s.kind} has its own one-step law (use 1 or auto)")  # fmt: skip
    if isinstance(s, UAVRatesSpec):
        return UAVRates(dt=dt, u_max=s.u_max, saturation=sat)
    if isinstance(s, SkidSteerSpec):
        return SkidSteer(dt=dt, v_max=s.v_max, omega_max=np.deg2rad(s.omega_max_deg), saturation=sat)
    if isinstance(s, ExpressionSystemSpec):
        dynamics = dynamics if dynamics is not None else make_dynamics(spec)
        return ExpressionSystem(dynamics, compiled=spec.solver.backend == "numba", saturation=sat, id_steps=id_steps)
    dynamics = dynamics if dynamics is not None else make_dynamics(spec)  # A and B made discrete when continuous
    return LinearSystem(dynamics.a, dynamics.b, s.u_lower, s.u_upper, dt, saturation=sat, id_steps=id_steps)


def build_system(spec: ConfigSpec) -> ControlAffineSystem:
    """The system of ``spec``, constructed once: ``solver.id_steps`` (``auto`` through the ID-law
    diagnosis of :mod:`vmcdp_cli.spec.id_steps`) is resolved on its dynamics first."""
    dynamics = make_dynamics(spec)
    return make_system(spec, system_id_steps(spec, dynamics), dynamics)


# ------------------------------------------------------------------ the cost
def make_cost(spec: ConfigSpec, system: ControlAffineSystem):
    """The stage cost of ``spec`` on ``system``'s planning coordinates (quadratic, minimum time or expressions)."""
    c = spec.cost
    k = len(system.plan_dims)
    angles = plan_angles(system)  # wrapped in the cost (issue 19)
    if isinstance(c, QuadraticCostSpec):
        return QuadraticTrackingCost(cost_matrix(c.Q), cost_matrix(c.R), system.plan_dims, angle_plan=angles)
    if isinstance(c, ExpressionCostSpec):
        consts = spec.system.constants if isinstance(spec.system, ExpressionSystemSpec) else {}
        return ExpressionCost(
            c.state, c.control, system.dt, system.plan_dims, system.state_names, system.control_names, consts,
            angle_plan=angles,
        )
    return MinimumTimeCost(system.plan_dims)


def build_scenario(spec: ConfigSpec, system: ControlAffineSystem | None = None) -> Scenario:
    """Turn a validated config into numerical objects.

    Parameters
    ----------
    spec : ConfigSpec
    system : ControlAffineSystem, optional
        The system :func:`build_system` constructed for ``spec`` (the one the checks ran on); built here
        when not given.
    """
    system = build_system(spec) if system is None else system
    cost = make_cost(spec, system)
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
        plant=plant_settings(spec),
        constants=dict(spec.system.constants) if isinstance(spec.system, ExpressionSystemSpec) else {},
    )


def plant_settings(spec: ConfigSpec) -> GymPlantSettings | None:
    """The ``plant:`` section as :class:`~vmcdp_cli.model.plant.GymPlantSettings`; None for ``kind: model``."""
    pl = spec.plant
    if pl.kind != "gymnasium":
        return None
    action = None if pl.action is None else tuple(str(e) for e in pl.action)
    return GymPlantSettings(pl.id, dict(pl.make_kwargs), pl.episodes, pl.seed, pl.max_episode_steps,
                            tuple(str(e) for e in pl.observation), action, pl.solved_return,
                            pl.trajectory_episodes)  # fmt: skip


def dump_config(spec: ConfigSpec) -> str:
    """The resolved config as YAML text."""
    return yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False)


def config_dict(spec: ConfigSpec) -> dict[str, Any]:
    return spec.model_dump(mode="json")
