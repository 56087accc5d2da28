"""Compiled planning path (numba), one for every system that gives a :class:`~vmcdp_cli.model.codegen.KernelSpec`.

A system's ``kernel_spec()`` names (built-ins) or prints (expression and linear systems) three
``@njit`` functions, ``make_aux``, ``id_step`` and ``node_state``; :mod:`vmcdp_cli.model.codegen` adds
the stage cost (quadratic, minimum-time or printed from an expression cost) and the generic
kernels of :mod:`vmcdp_cli.planning.kernels.template`, and :mod:`vmcdp_cli.expr.jit_cache` imports the
module from the cache directory. Constraints (circles and state boxes) are passed as arrays.

Then one compiled call does a whole planning step: ID-VMC-VI's eq. 15 value iteration, the
eq. 16 lookahead and the eq. 18 control (:meth:`CompiledModel.vmc_plan`), or ID-VI's eq. 8 policy
evaluation, the eq. 9 lookahead and the eq. 10 control (:meth:`CompiledModel.id_vi_plan`). The
VMC reference state is computed in Python and passed in, and the planners call their
``infeasible_fallback`` in Python when no candidate is feasible.

The numpy implementations in :mod:`.common`, :mod:`.id_vi` and :mod:`.id_vmc_vi` are the
reference (``solver.backend: numpy``); tests check that both give the same values, scores,
states-to-reach and controls.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from vmcdp_cli.model.codegen import header_dependencies
from vmcdp_cli.model.cost_source import MINIMUM_TIME_COST, QUADRATIC_COST, expression_cost_source
from vmcdp_cli.model.constraints import CircleObstacle, StateBox
from vmcdp_cli.model.costs import COST_KINDS, Cost
from vmcdp_cli.expr.jit_cache import load_kernel_module, warn_once
from vmcdp_cli.model.grid import FULL_TURN_TOL
from vmcdp_cli.model.pcp import DEGENERATE_LENGTH
from vmcdp_cli.planning.kernels import borrowed



TEMPLATE_PATH = Path(__file__).with_name("template.py")


def kernel_module_source(system_source: str, cost_source: str, plan_dims, angle_dims=()) -> str:
    """A complete kernel module: system header, cost, and the generic kernels of the template.

    ``ANGLE_PLAN`` marks the planning coordinates that are angles (states in ``angle_dims``):
    the kernels wrap their differences, and a grid axis of one spanning a full turn
    (``FULL_TURN_TOL``, :mod:`vmcdp_cli.model.grid`) is periodic.
    """
    dims = ", ".join(str(int(d)) for d in plan_dims)
    angles = ", ".join("True" if int(d) in {int(a) for a in angle_dims} else "False" for d in plan_dims)
    template = TEMPLATE_PATH.read_text(encoding="utf-8")
    consts = (f"\nPLAN_DIMS = np.array([{dims}], dtype=np.int64)\nANGLE_PLAN = np.array([{angles}], dtype=np.bool_)\n"
              f"FULL_TURN_TOL = {float(FULL_TURN_TOL)!r}\nDEGENERATE_LENGTH = {float(DEGENERATE_LENGTH)!r}\n"
              f"HAS_ANGLES = {'True' if 'True' in angles else 'False'}\n")  # fmt: skip
    return system_source + consts + cost_source + "\n" + template


def _cost_source(cost: Cost) -> str:
    """The kernel module's ``stage`` for ``cost``: the fixed quadratic or minimum-time one, or printed from its trees."""
    if cost.kind == "quadratic":
        return QUADRATIC_COST
    if cost.kind == "minimum_time":
        return MINIMUM_TIME_COST
    sym = cost.symbolic_cost()
    return expression_cost_source(sym.state_part, sym.control_part, sym.x, sym.z_d, sym.u, sym.angle_pairs)


class CompiledModel:
    """The compiled kernels of one problem and the arrays they take besides the state.

    Attributes
    ----------
    path : str
        ``"compiled"``: which path the planners take (tests assert it).
    module : module
        The generated kernel module.
    q, r : ndarray, shape (k, k) and (m, m)
        A quadratic cost's weights (zeros for any other cost; its stage function ignores them).
    dt : float
        The time step T, read from the system (its one owner) at every kernel call.
    constraint_arrays : tuple of ndarray
        ``(centers (c, 2), radii (c,), cdims (c, 2), bdim (b,), blo (b,), bhi (b,))``: the circle obstacles
        and the state-box rows, in the order the kernels take them.
    prune_bound : tuple of (float, float)
        ``(stage_floor, step_reach)`` of the lookahead's pruning bound: every stage costs at least
        ``stage_floor``, and one step moves the planning coordinates by at most ``step_reach`` (inf where
        the system does not bound it, or where the floor is 0 and the reach is not needed).
    """

    path = "compiled"

    def __init__(self, problem):
        system, cost, cons = problem.system, problem.cost, problem.constraints
        spec = system.kernel_spec()
        source = kernel_module_source(spec.source, _cost_source(cost), system.plan_dims, system.angle_dims)
        # the template imports borrowed(): its text is part of the cache key like the system's own files
        self.module = load_kernel_module(source, (*spec.dependencies, *header_dependencies(), borrowed.__file__))
        self.consts = np.asarray(spec.consts, dtype=float)
        self.plan_dims = np.asarray(system.plan_dims, dtype=np.int64)
        k, m = len(system.plan_dims), system.m
        weights = cost.weights()
        if weights is not None:
            self.q, self.r = np.asarray(weights[0], float), np.asarray(weights[1], float)
        else:
            self.q, self.r = np.zeros((k, k)), np.zeros((m, m))
        self.nonnegative = bool(cost.nonnegative)
        obs = [c for c in cons.items if isinstance(c, CircleObstacle)]
        self.centers = np.array([o.center for o in obs], dtype=float).reshape(-1, 2)
        self.radii = np.array([o.radius for o in obs], dtype=float)
        self.cdims = np.array([o.dims for o in obs], dtype=np.int64).reshape(-1, 2)
        boxes = [c for c in cons.items if isinstance(c, StateBox)]
        rows = [(d, lo, hi) for b in boxes for d, lo, hi in zip(b.dims, b.lower, b.upper)]
        self.bdim = np.array([r[0] for r in rows], dtype=np.int64)
        self.blo = np.array([r[1] for r in rows], dtype=float)
        self.bhi = np.array([r[2] for r in rows], dtype=float)
        self.n, self.m = system.n, m
        _check_periodic_axes(problem.state_grid, system)
        st = problem.settings
        self._system = system
        self.constraint_arrays = (self.centers, self.radii, self.cdims, self.bdim, self.blo, self.bhi)
        self._settings = (float(st.tol), int(st.max_sweeps), float(st.penalty), float(st.reach_tol))
        self._lookahead = (int(st.lookahead_max_steps), bool(st.lookahead_prune and self.nonnegative))
        # the pruning bound of the lookahead: every stage costs at least stage_floor, and a step moves the
        # planning coordinates by at most step_reach (inf where the system does not bound it)
        floor = float(cost.stage_floor(system.dt))
        self.prune_bound = (floor, float(system.max_plan_step()) if floor > 0.0 else float("inf"))

    @property
    def dt(self) -> float:
        """The time step T, read from the system, its one owner (the cost holds none, :mod:`vmcdp_cli.model.costs`)."""
        return float(self._system.dt)

    def aux(self, theta: np.ndarray) -> np.ndarray:
        """The system's per-step array for parameters ``theta``."""
        return self.module.make_aux(np.asarray(theta, dtype=float), self.consts)

    def vmc_plan(self, x, z_d, z_ref, theta, v_nodes, v_max, initial):
        """One ID-VMC-VI step; returns (u (m,), best (-1: none feasible), points, V, sweeps, converged, l)."""
        tol, max_sweeps, penalty, reach_tol = self._settings
        max_steps, prune = self._lookahead
        return self.module.vmc_plan(
            x, z_d, z_ref, theta, self.consts, v_nodes, v_max, initial, tol, max_sweeps, penalty, reach_tol,
            max_steps, prune, *self.prune_bound, self.plan_dims, self.q, self.r, self.dt, *self.constraint_arrays,
            self.n, self.m,
        )  # fmt: skip

    def id_vi_plan(self, x, z_d, theta, nodes, grid, initial, command_candidate=False):
        """One ID-VI step; returns (u (m,), best, V, sweeps, converged, l).

        ``best`` is a node index, ``len(nodes)`` for the command itself (a candidate when
        ``command_candidate``), or -1 when no candidate is feasible.
        """
        tol, max_sweeps, penalty, reach_tol = self._settings
        max_steps, prune = self._lookahead
        return self.module.id_vi_plan(
            x, z_d, theta, self.consts, nodes, *_grid_arrays(grid), initial, tol, max_sweeps, penalty,
            reach_tol, max_steps, prune, *self.prune_bound, bool(command_candidate), self.plan_dims, self.q, self.r,
            self.dt, *self.constraint_arrays, self.n, self.m,
        )  # fmt: skip


def _check_periodic_axes(grid, system) -> None:
    """The kernels treat an angle axis spanning a full turn as periodic; the grid must say the same.

    Raises
    ------
    ValueError
        The grid was built without ``angles`` (``Grid.uniform(..., angles=plan_angles(system))``).
    """
    from vmcdp_cli.model.grid import FULL_TURN_TOL
    from vmcdp_cli.model.tracking import plan_angles

    full_turn = tuple(
        a for a in plan_angles(system) if abs(grid.upper[a] - grid.lower[a] - 2.0 * np.pi) <= FULL_TURN_TOL
    )
    if tuple(grid.periodic) != full_turn:
        raise ValueError(
            f"state grid periodic axes {tuple(grid.periodic)} differ from the angle axes spanning a full turn "
            f"{full_turn}: build it with Grid.uniform(..., angles=plan_angles(system))"
        )


def _grid_arrays(grid):
    return (
        np.asarray(grid.lower, float), np.asarray(grid.upper, float), np.asarray(grid.spacing, float),
        np.asarray(grid.nodes, dtype=np.int64), grid.strides,
    )  # fmt: skip


def supports_fast_path(problem) -> bool:
    """Whether the compiled path applies to ``problem`` (backend numba, a kernel spec, known cost and constraints)."""
    system, cost, cons = problem.system, problem.cost, problem.constraints
    if problem.settings.backend != "numba" or not hasattr(system, "kernel_spec"):
        return False
    if getattr(cost, "kind", None) not in COST_KINDS:
        return False
    return all(isinstance(c, (CircleObstacle, StateBox)) for c in cons.items)


def fast_lookahead(model: CompiledModel, problem, x0, z_d, theta_hat, candidates, values, prune=None, aux=None):
    """Compiled twin of :func:`..common.lookahead` (same arguments and results up to pruning).

    ``aux`` is ``model.aux(theta_hat)`` when the caller already has it.
    """
    st = problem.settings
    aux = model.aux(theta_hat) if aux is None else aux
    prune = st.lookahead_prune if prune is None else prune
    prune = bool(prune and model.nonnegative and np.all(values >= 0))
    return model.module.lookahead_kernel(
        np.asarray(x0, float), np.asarray(z_d, float), aux, np.ascontiguousarray(candidates, dtype=float),
        np.asarray(values, float), st.lookahead_max_steps, st.reach_tol, model.plan_dims, model.q, model.r,
        model.dt, *model.constraint_arrays, model.n, model.m, prune, *model.prune_bound,
    )  # fmt: skip


def fast_pcp_values(model: CompiledModel, problem, reference_state, z_d, theta_hat, v_nodes, initial, aux=None):
    """Compiled twin of the eq. 15 value iteration of ID-VMC-VI; returns (points, V, sweeps, converged)."""
    st = problem.settings
    aux = model.aux(theta_hat) if aux is None else aux
    return model.module.pcp_value_kernel(
        np.asarray(reference_state, float), np.asarray(z_d, float), aux, np.asarray(v_nodes, float),
        float(problem.v_max), np.asarray(initial, float), st.tol, st.max_sweeps, st.penalty, st.reach_tol,
        model.plan_dims, model.q, model.r, model.dt, *model.constraint_arrays, model.n, model.m,
    )  # fmt: skip


def fast_id_vi_values(model: CompiledModel, problem, z_d, theta_hat, initial, aux=None):
    """Compiled twin of ID-VI's eq. 8 policy evaluation on the state grid; returns (V, sweeps, converged)."""
    st = problem.settings
    aux = model.aux(theta_hat) if aux is None else aux
    grid = problem.state_grid
    return model.module.id_vi_values(
        np.ascontiguousarray(grid.points()), np.asarray(z_d, float), aux, *_grid_arrays(grid),
        np.asarray(initial, float), st.tol, st.max_sweeps, st.penalty, st.reach_tol, model.plan_dims, model.q,
        model.r, model.dt, *model.constraint_arrays, model.n, model.m,
    )  # fmt: skip


def fast_control(model: CompiledModel, x, z, aux) -> np.ndarray:
    """The saturated ID control toward ``z`` through the system's compiled kernel, shape (m,)."""
    return model.module.control_toward(np.asarray(x, float), np.asarray(z, float), aux, model.n, model.m)


@contextmanager
def compile_guard(planner):
    """Around a planner's first compiled call: a numba compilation error switches it to the numpy path.

    Defence in depth (every construct the printer emits is tested to compile): a validated config
    must not end in a traceback. Says so once on stderr.
    """
    from numba.core.errors import NumbaError

    try:
        yield
    except NumbaError as exc:
        warn_once(f"compile-{planner.name}", f"{planner.name}: the compiled path failed to compile "
                  f"({type(exc).__name__}); using the numpy path")  # fmt: skip
        planner.fast = None
        planner.path = "numpy"
