"""The cross-field rules of a schema-valid spec: every problem as ``(field path, message)``.

Two stages: :func:`system_section_problems` (the rules a system cannot be constructed without), then
:func:`check_with_system` (every other rule, on the system :func:`vmcdp_cli.spec.build.build_system`
constructed: grids, costs, commands, obstacles, adaptation, the methods and the ID law).
:func:`check_consistency` runs both.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from vmcdp_cli.errors import ConfigWarning
from vmcdp_cli.expr.expressions import ExpressionError, check_name, parse
from vmcdp_cli.methods import BASELINE_NAMES, QP_SOLVERS, method_row, nmpc_solver_of
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.reference import tangent_to_obstacle
from vmcdp_cli.model.systems import LinearSystem
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.model.systems.expression import ExpressionSystem
from vmcdp_cli.planning import method_unavailable
from vmcdp_cli.spec.build import build_system, cost_matrix, make_cost
from vmcdp_cli.spec.cost_sign import check_cost_sign
from vmcdp_cli.spec.id_steps import id_law_diagnosis, resolve_id_steps
from vmcdp_cli.spec.plant_checks import plant_problems
from vmcdp_cli.spec.schema import (
    MAX_STEPS,
    AdaptationSpec,
    ConfigSpec,
    ExpressionCostSpec,
    ExpressionSystemSpec,
    LinearSpec,
    QuadraticCostSpec,
)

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


def _check_time(s) -> list[tuple[str, str]]:
    """``system.time``, ``system.discretization`` and ``system.velocities`` agree (issue 27)."""
    if not isinstance(s, (ExpressionSystemSpec, LinearSpec)):
        return []
    if s.time == "discrete" and s.discretization is not None:
        return [("system.discretization", "applies only with system.time: continuous (a discrete model is "
                 "already the step x+ = F + G u)")]  # fmt: skip
    if s.time == "continuous" and s.discretization is None:
        return [("system.discretization", "is required with system.time: continuous: euler, semi_implicit, "
                 "zoh or rk4")]  # fmt: skip
    velocities = getattr(s, "velocities", [])
    if s.discretization != "semi_implicit":
        return [("system.velocities", "applies only with system.discretization: semi_implicit")] if velocities else []
    if isinstance(s, ExpressionSystemSpec) and not velocities:
        return [("system.velocities", "semi_implicit needs the velocity states, stepped first (for example [w])")]
    out = [(f"system.velocities.{i}", f"{v!r} is not a state") for i, v in enumerate(velocities) if v not in s.states]
    if len(set(velocities)) != len(velocities):
        out.append(("system.velocities", "names a state twice"))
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
    return system_section_problems(spec) or check_with_system(spec, build_system(spec), methods)


def system_section_problems(spec: ConfigSpec) -> list[tuple[str, str]]:
    """The rules that must pass before the system can be constructed: the number of closed-loop steps,
    and the names, shapes and expressions of an expression system or the matrices of a linear one."""
    out: list[tuple[str, str]] = []
    sim = spec.simulation
    ratio = sim.horizon / sim.dt
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        return [("simulation.horizon", f"horizon / dt must give at most {MAX_STEPS} steps; got {ratio:.3g}")]
    s = spec.system
    out = _check_time(s)
    if out:
        return out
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
    return out


def check_with_system(
    spec: ConfigSpec, system: ControlAffineSystem, methods: list[str] | None = None
) -> list[tuple[str, str]]:
    """Every cross-field rule after :func:`system_section_problems`, on ``system`` (built from ``spec``).

    Parameters
    ----------
    spec : ConfigSpec
    system : ControlAffineSystem
        The system :func:`vmcdp_cli.spec.build.build_system` constructed for ``spec``.
    methods : list of str, optional
        The methods that will run (default ``spec.methods``).
    """
    out: list[tuple[str, str]] = []
    run_methods = list(spec.methods if methods is None else methods)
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
            make_cost(spec, system)
        except ExpressionError as exc:
            out.append(("cost", str(exc)))
    if isinstance(c, QuadraticCostSpec):
        for name, size in (("Q", k), ("R", m)):
            mat = cost_matrix(getattr(c, name))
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
        out += check_cost_sign(spec, system, k)
    if not out:
        out += _check_baselines(spec, system, run_methods)
    if not out:
        out += _check_id_law(spec, system, run_methods)
    if not out:
        out += plant_problems(spec, system)  # opens a gymnasium environment once: last, on a config otherwise sound
    return out


ID_METHODS = ("id-vi", "id-vmc-vi")

def _check_id_law(spec: ConfigSpec, system: ControlAffineSystem, methods: list[str]) -> list[tuple[str, str]]:
    """Whether the ID law can reach arbitrary nearby states (issue 10): errors, and a warning for ``id_steps: 1``."""
    setting = spec.solver.id_steps
    multi_ok = isinstance(system, (ExpressionSystem, LinearSystem))
    if setting != "auto" and setting > 1 and not multi_ok:
        return [("solver.id_steps", f"the multi-step law is available for expression and linear systems; "
                 f"{spec.system.kind} has its own one-step law (use 1 or auto)")]  # fmt: skip
    if not any(m in ID_METHODS for m in methods) or not multi_ok:
        return []
    diag = id_law_diagnosis(spec, system.dynamics)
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
    cost = make_cost(spec, system)
    return ["vi"] + [m for m in ("lqr", "nmpc") if method_unavailable(m, system, cost, None) is None]


def _check_baselines(spec: ConfigSpec, system: ControlAffineSystem, methods: list[str]) -> list[tuple[str, str]]:
    """The baselines that will run (lqr, nmpc, ...) apply to this problem and their packages are installed."""
    out: list[tuple[str, str]] = _check_nmpc_solvers(spec, methods)
    if out or not any(m in BASELINE_NAMES for m in methods):
        return out
    cost = make_cost(spec, system)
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
