"""Compiled planning path (numba), one for every system that gives a :class:`~vmcdp_cli.model.codegen.KernelSpec`.

A system's ``kernel_spec()`` names (built-ins) or prints (expression and linear systems) three
``@njit`` functions, ``make_aux``, ``id_step`` and ``node_state``; :mod:`vmcdp_cli.model.codegen` adds
the stage cost (quadratic, minimum-time or printed from an expression cost) and the generic
kernels of :mod:`vmcdp_cli.planning.kernels.template`, and :mod:`vmcdp_cli.expr.jit_cache` imports the
module from the cache directory. The kernels take their data as the named structures of
:mod:`vmcdp_cli.planning.kernels.kernel_args` (system, stage cost, constraints as arrays, grid,
settings), which :class:`CompiledModel` builds.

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
from vmcdp_cli.planning.kernels import borrowed, kernel_args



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
    """The compiled kernels of one problem and the structures they take besides the state.

    The kernels' data are the named structures of :mod:`vmcdp_cli.planning.kernels.kernel_args`,
    built here and passed as the plain tuples of their fields (:meth:`fields`, kept until ``system.dt``
    or ``prune_bound`` changes, so that ``dt`` comes from the system and a changed bound is seen).

    Attributes
    ----------
    path : str
        ``"compiled"``: which path the planners take (tests assert it).
    module : module
        The generated kernel module.
    consts : ndarray, shape (c,)
        The constants of the system's ``make_aux``.
    plan_dims : ndarray of int64, shape (k,)
        State index of each planning coordinate.
    cost : StageCost
        The quadratic weights ``q`` (k, k) and ``r`` (m, m) (zeros for any other cost; its stage
        function ignores them).
    constraints : Constraints
        The circle obstacles and the state-box rows.
    evaluation : Evaluation
        tol, max_sweeps, penalty, reach_tol of the solver settings.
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
        # the template imports borrowed() and the structures: their text is part of the cache key like
        # the system's own files
        deps = (*spec.dependencies, *header_dependencies(), borrowed.__file__, kernel_args.__file__)
        self.module = load_kernel_module(source, deps)
        self.consts = np.asarray(spec.consts, dtype=float)
        self.plan_dims = np.asarray(system.plan_dims, dtype=np.int64)
        self.n, self.m = system.n, system.m
        self.cost = kernel_args.stage_cost(cost, len(system.plan_dims), system.m)
        self.nonnegative = bool(cost.nonnegative)
        self.constraints = kernel_args.constraint_arrays(cons.items)
        _check_periodic_axes(problem.state_grid, system)
        st = problem.settings
        self._system = system
        self.evaluation = kernel_args.evaluation(st)
        self._lookahead = (int(st.lookahead_max_steps), bool(st.lookahead_prune and self.nonnegative))
        # the pruning bound of the lookahead: every stage costs at least stage_floor, and a step moves the
        # planning coordinates by at most step_reach (inf where the system does not bound it)
        floor = float(cost.stage_floor(system.dt))
        self.prune_bound = (floor, float(system.max_plan_step()) if floor > 0.0 else float("inf"))
        self._key = None  # (system.dt, prune_bound) of the cached call tuples
        self._line = (None, None, None)  # (v_nodes, v_max, its PcpLine tuple)
        self._grid = (None, None, None)  # (nodes, grid, its StateGrid tuple)

    def fields(self) -> tuple:
        """``(system, cost, constraints, evaluation, look)`` as the plain tuples the entry points take.

        Built again only when ``system.dt`` or :attr:`prune_bound` changed (a plain tuple dispatches
        about three times faster than a named one, :mod:`vmcdp_cli.planning.kernels.template`).
        """
        key = (self._system.dt, self.prune_bound)
        if key != self._key:
            self._fields = (tuple(self.system), tuple(self.cost), tuple(self.constraints), tuple(self.evaluation),
                            tuple(self.look()))  # fmt: skip
            self._key = key
        return self._fields

    def _line_fields(self, v_nodes, v_max) -> tuple:
        nodes, vmax, line = self._line
        if v_nodes is not nodes or v_max != vmax:
            line = tuple(kernel_args.pcp_line(v_nodes, v_max))
            self._line = (v_nodes, v_max, line)
        return line

    def _grid_fields(self, nodes, grid) -> tuple:
        held_nodes, held_grid, fields = self._grid
        if nodes is not held_nodes or grid is not held_grid:
            fields = tuple(kernel_args.state_grid(grid, nodes))
            self._grid = (nodes, grid, fields)
        return fields

    @property
    def dt(self) -> float:
        """The time step T, read from the system, its one owner (the cost holds none, :mod:`vmcdp_cli.model.costs`)."""
        return float(self._system.dt)

    @property
    def system(self) -> kernel_args.KernelSystem:
        """The system's structure, ``dt`` read from the system now."""
        return kernel_args.kernel_system(self._system, self.consts, self.plan_dims)

    def look(self) -> kernel_args.Lookahead:
        """The lookahead's structure: the settings' max_steps and prune (off for a cost that can be negative)."""
        max_steps, prune = self._lookahead
        return kernel_args.lookahead(max_steps, prune, self.prune_bound)

    def aux(self, theta: np.ndarray) -> np.ndarray:
        """The system's per-step array for parameters ``theta``."""
        return self.module.make_aux(np.asarray(theta, dtype=float), self.consts)

    def vmc_plan(self, x, z_d, z_ref, theta, v_nodes, v_max, initial):
        """One ID-VMC-VI step; returns (u (m,), best (-1: none feasible), points, V, sweeps, converged, l)."""
        return self.module.vmc_plan(x, z_d, z_ref, theta, self._line_fields(v_nodes, v_max), initial, *self.fields())

    def id_vi_plan(self, x, z_d, theta, nodes, grid, initial, command_candidate=False):
        """One ID-VI step; returns (u (m,), best, V, sweeps, converged, l).

        ``best`` is a node index, ``len(nodes)`` for the command itself (a candidate when
        ``command_candidate``), or -1 when no candidate is feasible.
        """
        return self.module.id_vi_plan(
            x, z_d, theta, self._grid_fields(nodes, grid), initial, bool(command_candidate), *self.fields()
        )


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
    look = kernel_args.lookahead(st.lookahead_max_steps, prune, model.prune_bound)
    return model.module.lookahead_kernel(
        np.asarray(x0, float), np.asarray(z_d, float), aux, np.ascontiguousarray(candidates, dtype=float),
        np.asarray(values, float), prune, tuple(model.system), tuple(model.cost), tuple(model.constraints),
        tuple(kernel_args.evaluation(st)), tuple(look),
    )  # fmt: skip


def fast_pcp_values(model: CompiledModel, problem, reference_state, z_d, theta_hat, v_nodes, initial, aux=None):
    """Compiled twin of the eq. 15 value iteration of ID-VMC-VI; returns (points, V, sweeps, converged)."""
    aux = model.aux(theta_hat) if aux is None else aux
    return model.module.pcp_value_kernel(
        np.asarray(reference_state, float), np.asarray(z_d, float), aux,
        tuple(kernel_args.pcp_line(v_nodes, problem.v_max)), np.asarray(initial, float), tuple(model.system),
        tuple(model.cost), tuple(model.constraints), tuple(kernel_args.evaluation(problem.settings)),
    )  # fmt: skip


def fast_id_vi_values(model: CompiledModel, problem, z_d, theta_hat, initial, aux=None):
    """Compiled twin of ID-VI's eq. 8 policy evaluation on the state grid; returns (V, sweeps, converged)."""
    aux = model.aux(theta_hat) if aux is None else aux
    grid = problem.state_grid
    return model.module.id_vi_values(
        np.asarray(z_d, float), aux, tuple(kernel_args.state_grid(grid, grid.points())), np.asarray(initial, float),
        tuple(model.system), tuple(model.cost), tuple(model.constraints), tuple(kernel_args.evaluation(problem.settings)),
    )  # fmt: skip


def fast_control(model: CompiledModel, x, z, aux) -> np.ndarray:
    """The saturated ID control toward ``z`` through the system's compiled kernel, shape (m,)."""
    return model.module.control_toward(np.asarray(x, float), np.asarray(z, float), aux, tuple(model.system))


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
