"""Classical value iteration over the state grid x action grid (eq. 4-6).

Bellman operator (eq. 4)::

    V_{j+1}(x) = min_{u in A^m} { L(x, u) + V_j(F(x) + G(x) u) },   x in S^n

with V interpolated multilinearly at off-grid next states, ``V = penalty`` at
nodes that violate a constraint and for next states off the grid, V capped at
``penalty``, and ``V = 0`` at (and within ``reach_tol`` of) the target.
Stopping rule: ``max |V_{j+1} - V_j| < tol`` or ``max_sweeps``. The control is
the greedy action of eq. 6 at the current state.

Iteration scheme (``settings.vi_scheme``, config ``solver.vi.scheme``, issue 30):
``"value_iteration"`` runs full Bellman sweeps only (the reference);
``"modified_policy_iteration"`` (the default) follows each full sweep, which also
gives the greedy action of every node, with up to ``vi_evaluation_sweeps`` cheap
sweeps that evaluate that fixed policy (:mod:`.vi_policy_evaluation`: one
interpolation per node, no action search). Both stop on the same rule, a full
sweep that changes V by less than ``tol``; the new scheme also requires the
greedy policy unchanged. ``sweeps`` counts the full sweeps, ``evaluation_sweeps``
the others (see docs/method.md on why the fixed point is the reference's).

Memory: the (state, action) pairs of a sweep are streamed in chunks of at most
``settings.chunk_bytes`` of working memory, so nothing of size D^(n+m) is ever
held; the tables are O(D^n) (V, its successor, F and G at the nodes). The
compiled kernels (``backend="numba"``; with state constraints the branch and
bound only, on grids without a periodic axis) visit the pairs one at a time
and hold no chunk at all; the numpy path is the reference they are tested
against.

Search over the actions: on the compiled path the minimum of eq. 4 is found
by an exact branch and bound over blocks of the action lattice
(:mod:`.vi_branch_bound`, ``search = "branch_and_bound"``, the default), which
visits a few hundred of the ``D^m`` actions per state; ``search = "exhaustive"``
runs the exhaustive kernels it is tested against. ``pairs_visited`` and
``blocks_bounded`` count the (state, action) pairs evaluated and the action
blocks bounded in the last plan (sweeps plus the greedy step); they are also
in ``PlanInfo.extra``.
"""

from __future__ import annotations

import warnings

import numpy as np
from numba.core.errors import NumbaPerformanceWarning

from vmcdp_cli.model.constraints import CircleObstacle, StateBox
from vmcdp_cli.planning.kernels import kernel_args
from vmcdp_cli.planning.kernels.kernel_args import ActionSet, SharedG, ValueGrid, kernel_array
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.systems.base import wrap_angle
from vmcdp_cli.model.tracking import plan_distance
from vmcdp_cli.planning.base import PlanInfo, Planner
from vmcdp_cli.planning.vi_policy_evaluation import evaluate_greedy_policy
from vmcdp_cli.planning.kernels.vi_exhaustive import vi_min_over_actions, vi_min_over_actions_const_g
from vmcdp_cli.planning.kernels.action_tree import build_action_tree, shared_displacements
from vmcdp_cli.planning.kernels.range_min import build_range_min, range_min_levels
from vmcdp_cli.planning.kernels.vi_branch_bound import NO_PARALLEL_LOOP_WARNING, vi_min_over_actions_bnb


def _bytes_per_pair(n: int) -> int:
    """Bytes of working memory per (state, action) pair inside one numpy chunk."""
    corners = 2**n
    return 8 * (3 * n + 2 * corners + 6)


class VIPlanner(Planner):
    """Classical VI (eq. 4-6) over the state grid x action grid.

    Attributes
    ----------
    search : {"branch_and_bound", "exhaustive"}
        How the compiled path finds the minimum over actions (the same minimum either way).
    pairs_visited : int
        (state, action) pairs evaluated by the last :meth:`plan` (sweeps and greedy step). For
        ``search = "exhaustive"`` it is the full count, rows x ``D^m`` per call (the shared-G
        exhaustive kernel may stop its cost-ordered scan earlier).
    blocks_bounded : int
        Action blocks whose lower bound the last :meth:`plan` evaluated (branch and bound only).
    """

    name = "vi"
    SEARCHES = ("branch_and_bound", "exhaustive")
    SCHEMES = ("modified_policy_iteration", "value_iteration")

    def __init__(self, problem: Problem):
        super().__init__(problem)
        system = problem.system
        if len(system.plan_dims) != system.n:
            raise ConfigError.single("methods", "vi needs the state grid to cover the whole state")
        if problem.action_grid is None:
            raise ConfigError.single("action_grid", "vi needs an action grid")
        if problem.action_grid.ndim != system.m:
            raise ConfigError.single("action_grid", f"must have {system.m} axes, one per control")
        self.nodes = problem.state_grid.points()
        self.actions = problem.action_grid.points()
        self.control_cost = np.ascontiguousarray(problem.cost.control_part(self.actions), dtype=float)
        self.cost_order = np.argsort(self.control_cost, kind="stable")
        self.actions_by_cost = self.actions[self.cost_order]
        self.search = "branch_and_bound"
        self._tree = None
        self._value: np.ndarray | None = None
        self._hint: np.ndarray | None = None
        self._table: np.ndarray | None = None
        self._greedy: np.ndarray | None = None
        self.scheme = problem.settings.vi_scheme
        self.pairs_visited = 0
        self.blocks_bounded = 0
        self.evaluation_sweeps = 0
        # periodic angle axes (issue 19): the compiled kernels interpolate on the grid unrolled over three
        # turns, with drift rows and command in the branch nearest the command (see _kernel_grid)
        self._unrolled = problem.state_grid.unrolled() if problem.state_grid.periodic else None
        self._levels = range_min_levels(self._kernel_grid().nodes)
        self._constraint_arrays = self._constraint_data()

    @property
    def search_space_nodes(self) -> int:
        return self.problem.state_grid.size * self.problem.action_grid.size

    @property
    def pairs_per_chunk(self) -> int:
        return max(1, self.problem.settings.chunk_bytes // _bytes_per_pair(self.problem.system.n))

    @property
    def tree(self):
        """The :class:`~.action_tree.ActionTree` of the action lattice (built on first use)."""
        if self._tree is None:
            self._tree = build_action_tree(self.problem.action_grid.axes, self.control_cost)
        return self._tree

    def reset(self) -> None:
        self._value = None
        self._hint = None
        self._table = None
        self._greedy = None

    def _uses_branch_and_bound(self) -> bool:
        if self.search not in self.SEARCHES:
            raise ValueError(f"search must be one of {self.SEARCHES}, not {self.search!r}")
        prob = self.problem
        fits = not prob.constraints or self._constraint_arrays is not None
        return prob.settings.backend == "numba" and fits and self.search == "branch_and_bound"

    def _compiled_rows(self) -> bool:
        """Whether a compiled kernel takes every node in one call (else the numpy path streams chunks)."""
        return self.problem.settings.backend == "numba" and (not self.problem.constraints or self._uses_branch_and_bound())

    def _constraint_data(self):
        """State constraints as the branch-and-bound kernel's ``Constraints``, or None where it cannot take them.

        :func:`~vmcdp_cli.planning.kernels.kernel_args.constraint_arrays` (the layout of the kernel
        template: circles and one box row per bounded coordinate), each array a :func:`kernel_array`;
        empty arrays without constraints. None (the numpy path) for a constraint of another kind, or on
        a grid with a periodic axis (the kernels read it unrolled, where a segment test would need the
        shift too).
        """
        cons = self.problem.constraints
        circles = [c for c in cons.items if isinstance(c, CircleObstacle)]
        boxes = [c for c in cons.items if isinstance(c, StateBox)]
        if cons and (len(circles) + len(boxes) != len(cons.items) or self.problem.state_grid.periodic):
            return None
        arrays = kernel_args.constraint_arrays(cons.items)
        return type(arrays)(*(kernel_array(a, a.dtype) for a in arrays))

    def _kernel_grid(self):
        """The grid the compiled kernels interpolate on: the state grid, or it unrolled (periodic axes).

        On the unrolled grid (:meth:`~vmcdp_cli.model.grid.Grid.unrolled`) the kernels need no wrapping:
        each row's drift and the command are moved to the branch of each periodic angle nearest
        the command (:meth:`_kernel_rows`), so every next state within one step of less than
        ``pi - reach_tol`` in that angle lies on the unrolled grid, its reach test against the
        command is the wrapped one, and branch-and-bound boxes crossing the seam are bounded by the
        node values of both pieces.
        """
        return self.problem.state_grid if self._unrolled is None else self._unrolled[0]

    def _kernel_value(self, value: np.ndarray) -> np.ndarray:
        """``value`` on :meth:`_kernel_grid`."""
        return value if self._unrolled is None else np.ascontiguousarray(value[self._unrolled[1]])

    def _kernel_rows(self, drift_rows: np.ndarray, z_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command wrapped into the grid's turn and drift rows in the branch nearest it (periodic axes)."""
        if self._unrolled is None:
            return drift_rows, z_d
        grid = self.problem.state_grid
        z_k = grid.wrap(z_d)
        rows = np.array(drift_rows, dtype=float)
        for a in grid.periodic:
            rows[:, a] = z_k[a] - wrap_angle(z_k[a] - rows[:, a])
        return rows, z_k

    def _check_turn_per_step(self, drift: np.ndarray, g: np.ndarray) -> None:
        """Raise :class:`SimulationError` when one step can turn a periodic angle by ``pi - reach_tol`` or more.

        The compiled kernels' unrolled grid (:meth:`_kernel_grid`) is exact only below that; the numpy
        path wraps every next state and has no such limit.
        """
        prob = self.problem
        if self._unrolled is None or prob.settings.backend != "numba" or prob.constraints:
            return
        reach = np.max(np.abs(self.actions), axis=0)  # (m,)
        nodes = self.nodes
        for a in prob.state_grid.periodic:
            turn = float(np.max(np.abs(drift[:, a] - nodes[:, a]) + np.abs(g[:, a, :]) @ reach))
            if not turn < np.pi - prob.settings.reach_tol:
                raise SimulationError(
                    f"one VI step can turn {prob.system.state_names[prob.system.plan_dims[a]]} by {turn:.4g} rad, "
                    "not less than pi - reach_tol: the compiled VI kernels need less (they read the periodic axis "
                    "on a grid unrolled over three turns); use solver.backend: numpy, a smaller dt or smaller "
                    "control bounds"
                )

    def range_min_table(self, value: np.ndarray) -> np.ndarray:
        """Sparse range-minimum table of ``value`` (levels, K) used by the branch-and-bound bounds."""
        grid = self._kernel_grid()
        nodes, strides = kernel_array(grid.nodes, np.int64), kernel_array(grid.strides, np.int64)
        return build_range_min(kernel_array(self._kernel_value(value)), nodes, strides, self._levels)

    def warm_up(self, x, z_d, theta_hat) -> None:
        if self.problem.settings.backend != "numba":
            return
        n = self.problem.system.n
        m = self.problem.system.m
        one = np.zeros((1, n))
        args = (np.zeros(2**n), one, np.zeros(1), np.zeros(1))
        grid = ValueGrid(np.zeros(n), np.ones(n), np.full(n, 2, dtype=np.int64), np.ones(n, dtype=np.int64))
        bell = kernel_args.Bellman(np.zeros(n), 0.0, 1.0, 1.0)
        if not self._uses_branch_and_bound():  # only the kernels this search calls (each is a cold compile)
            vi_min_over_actions_const_g(args[0], one, one, args[2], args[3], grid, bell)
            vi_min_over_actions(args[0], one, np.zeros((1, n, 1)), args[2], ActionSet(np.zeros((1, 1)), args[3]),
                                grid, bell)  # fmt: skip
            return
        tiny = build_action_tree(tuple(np.array([-1.0, 1.0]) for _ in range(m)), np.zeros(2**m), leaf_actions=1)
        table = build_range_min(args[0], grid.counts, grid.strides, 2)
        self._bnb(args[0], table, one, np.zeros((1, n, m)), args[2], np.zeros((2**m, m)), np.zeros(2**m), tiny,
                  grid, bell, np.full(1, -1, dtype=np.int64), one)  # fmt: skip

    def _bnb(self, value, table, drift, g, state_cost, actions, control_cost, tree, grid, bell, hint, x_rows):
        """:func:`~.kernels.vi_branch_bound.vi_min_over_actions_bnb` on kernel arrays (``grid`` a ValueGrid, ``bell`` a Bellman)."""
        value, table, drift, g, state_cost, actions, control_cost = (
            kernel_array(a) for a in (value, table, drift, g, state_cost, actions, control_cost)
        )
        if g.shape[0] == 1:
            shared = shared_displacements(tree, actions, g[0], drift)
        else:
            shared = SharedG(*(np.zeros((1, drift.shape[1])),) * 3)
        with warnings.catch_warnings():  # a cold compile says the worker got no parallel loop: by design
            warnings.filterwarnings("ignore", message=NO_PARALLEL_LOOP_WARNING, category=NumbaPerformanceWarning)
            return vi_min_over_actions_bnb(
                value, table, drift, g, state_cost, kernel_array(x_rows), kernel_array(hint, np.int64),
                ActionSet(actions, control_cost), tree, shared, grid, bell, self._constraint_arrays,
            )  # fmt: skip

    def _min_over_actions(self, value, x_rows, drift_rows, g_rows, state_cost_rows, z_d, table=None, hint=None):
        """min_u {L + V(next)} and its argmin for a block of states, streaming the actions.

        Parameters
        ----------
        value : ndarray, shape (K,)
        x_rows, drift_rows : ndarray, shape (C, n)
        g_rows : ndarray, shape (C, n, m), or (1, n, m) for a G shared by every row
        state_cost_rows : ndarray, shape (C,)
        z_d : ndarray, shape (n,)
        table : ndarray, shape (levels, K), optional
            :meth:`range_min_table` of ``value`` (branch and bound; built here if not given).
        hint : ndarray of int64, shape (C,), optional
            Action tried first per row (branch and bound; -1 or None for none).

        Returns
        -------
        best : ndarray, shape (C,)
        best_action : ndarray of int, shape (C,)
        pairs : int
            (state, action) pairs evaluated.
        """
        prob = self.problem
        grid, st, cons = prob.state_grid, prob.settings, prob.constraints
        dt = prob.system.dt
        c = x_rows.shape[0]
        shared_g = g_rows.shape[0] == 1 or (g_rows.shape[0] > 0 and bool(np.all(g_rows == g_rows[:1])))
        kg = grid
        if table is None and self._uses_branch_and_bound():  # of V on the state grid: it unrolls V itself
            table = self.range_min_table(value)
        if st.backend == "numba" and not cons:  # compiled kernels: periodic axes unrolled (_kernel_grid)
            kg = self._kernel_grid()
            value = self._kernel_value(value)
            drift_rows, z_d = self._kernel_rows(drift_rows, z_d)
        grid_args = kernel_args.value_grid(kg)
        bell = kernel_args.bellman(z_d, st, prob.system)  # dt from the system, its one owner
        if self._uses_branch_and_bound():
            if hint is None:
                hint = np.full(c, -1, dtype=np.int64)
            g_kernel = np.ascontiguousarray(g_rows[:1] if shared_g else g_rows)
            best, arg, pairs, bounds = self._bnb(
                value, table, np.ascontiguousarray(drift_rows), g_kernel, np.ascontiguousarray(state_cost_rows),
                self.actions, self.control_cost, self.tree, grid_args, bell, hint, x_rows,
            )  # fmt: skip
            self.blocks_bounded += int(bounds.sum())
            return best, arg, int(pairs.sum())
        if st.backend == "numba" and not cons and shared_g and c > 0:
            # state-independent G (Example 1): precompute G u_a once, scan actions by increasing cost
            disp = self.actions_by_cost @ g_rows[0].T
            best, arg = vi_min_over_actions_const_g(
                kernel_array(value), kernel_array(drift_rows), kernel_array(disp), kernel_array(state_cost_rows),
                self.control_cost[self.cost_order], grid_args, bell,
            )  # fmt: skip
            return best, self.cost_order[arg], c * len(self.actions)
        if st.backend == "numba" and not cons:
            g_full = kernel_array(np.broadcast_to(g_rows, (c,) + g_rows.shape[1:]))
            best, arg = vi_min_over_actions(
                kernel_array(value), kernel_array(drift_rows), g_full, kernel_array(state_cost_rows),
                ActionSet(kernel_array(self.actions), self.control_cost), grid_args, bell,
            )  # fmt: skip
            return best, arg, c * len(self.actions)
        g_rows = np.broadcast_to(g_rows, (c,) + g_rows.shape[1:])
        best = np.full(c, np.inf)
        best_action = np.zeros(c, dtype=np.int64)
        a_chunk = min(len(self.actions), self.pairs_per_chunk)
        for a0 in range(0, len(self.actions), a_chunk):
            acts = self.actions[a0 : a0 + a_chunk]
            nxt = drift_rows[:, None, :] + np.einsum("cij,aj->cai", g_rows, acts)
            future = grid.interpolate(value, nxt, outside=st.penalty)
            future = np.where(plan_distance(prob.system, nxt, z_d) <= st.reach_tol, 0.0, future)
            if cons:
                start = np.repeat(x_rows, len(acts), axis=0)
                bad = cons.segment_violated(start, nxt.reshape(-1, nxt.shape[-1])).reshape(future.shape)
                future = np.where(bad, st.penalty, future)
            total = dt * (state_cost_rows[:, None] + self.control_cost[None, a0 : a0 + a_chunk]) + future
            arg = np.argmin(total, axis=1)
            val = total[np.arange(c), arg]
            better = val < best
            best[better] = val[better]
            best_action[better] = arg[better] + a0
        return best, best_action, c * len(self.actions)

    def value_function(self, z_d: np.ndarray, theta_hat: np.ndarray) -> tuple[np.ndarray, int, bool]:
        """Eq. 4 iterated to the stopping rule; returns (V (K,), sweeps, converged).

        Adds the pairs it evaluates to :attr:`pairs_visited` (reset by :meth:`plan`).
        """
        prob = self.problem
        system, st = prob.system, prob.settings
        nodes = self.nodes
        drift = np.ascontiguousarray(system.drift(nodes, theta_hat))
        g = np.ascontiguousarray(system.input_matrix(nodes, theta_hat))
        if len(g) and np.all(g == g[:1]):
            g = np.ascontiguousarray(g[:1])  # state-independent G: one (1, n, m) matrix for every row
        self._check_turn_per_step(drift, g)
        state_cost = np.ascontiguousarray(prob.cost.state_part(nodes, z_d))
        at_target = plan_distance(system, nodes, z_d) <= st.reach_tol
        infeasible = prob.constraints.violated(nodes) & ~at_target if prob.constraints else np.zeros(len(nodes), bool)
        warm = self._value is not None and st.warm_start
        value = self._value.copy() if warm else np.zeros(len(nodes))
        value[at_target] = 0.0
        value[infeasible] = st.penalty
        compiled = self._compiled_rows()
        bnb = self._uses_branch_and_bound()
        hint = self._hint if (bnb and warm and self._hint is not None) else np.full(len(nodes), -1, dtype=np.int64)
        scheme = self.scheme
        if scheme not in self.SCHEMES:
            raise ValueError(f"scheme must be one of {self.SCHEMES}, not {scheme!r}")
        mpi = scheme == "modified_policy_iteration" and st.vi_evaluation_sweeps > 0
        live = ~(at_target | infeasible)
        # the greedy policy the first improvement sweep is compared with: the previous plan's (warm start)
        previous = self._greedy.copy() if (mpi and warm and self._greedy is not None) else None
        greedy = np.zeros(len(nodes), dtype=np.int64)
        rows = len(nodes) if compiled else max(1, self.pairs_per_chunk // len(self.actions))
        sweeps, converged = 0, False
        eval_bytes = 0
        table = None
        if mpi and previous is not None:
            # warm start: first evaluate the previous step's greedy policy under this step's model and command
            # (cheap sweeps), so that the first improvement sweep starts from a V consistent with them
            value, k, eval_bytes = evaluate_greedy_policy(
                prob, nodes, drift, g, state_cost, self.actions, self.control_cost, previous, z_d, at_target,
                infeasible, value, st.vi_evaluation_sweeps,
            )  # fmt: skip
            self.evaluation_sweeps += k
        for sweeps in range(1, st.max_sweeps + 1):
            # improvement sweep: the full Bellman operator of eq. 4 with its exact minimum over the actions
            new = np.empty_like(value)
            table = self.range_min_table(value) if bnb else None
            for r0 in range(0, len(nodes), rows):
                sl = slice(r0, r0 + rows)
                g_sl = g if len(g) == 1 else g[sl]
                best, arg, pairs = self._min_over_actions(
                    value, nodes[sl], drift[sl], g_sl, state_cost[sl], z_d, table, hint[sl] if bnb else None
                )
                new[sl] = best
                greedy[sl] = arg
                self.pairs_visited += pairs
                if bnb:
                    hint[sl] = arg
            new = np.minimum(new, st.penalty)
            new[at_target] = 0.0
            new[infeasible] = st.penalty
            delta = float(np.max(np.abs(new - value)))
            value = new
            # the reference's stopping rule; modified policy iteration also needs the greedy policy unchanged
            stable = not mpi or (previous is not None and bool(np.array_equal(greedy[live], previous[live])))
            if delta < st.tol and stable:
                converged = True
                break
            if mpi and sweeps < st.max_sweeps:
                value, k, eval_bytes = evaluate_greedy_policy(
                    prob, nodes, drift, g, state_cost, self.actions, self.control_cost, greedy, z_d, at_target,
                    infeasible, value, st.vi_evaluation_sweeps,
                )  # fmt: skip
                self.evaluation_sweeps += k
                previous = greedy.copy()
        self._value = value
        self._hint = hint if bnb else None
        self._greedy = greedy if mpi else None
        self._table = self.range_min_table(value) if bnb else None
        extra = (self._table.nbytes + self.tree.nbytes + hint.nbytes) if bnb else 0
        if self._unrolled is not None and compiled:  # the unrolled copy of V and its source index
            extra += 2 * self._unrolled[1].nbytes
        if mpi:  # the greedy policy, the previous one, and the evaluation stencil
            extra += 2 * greedy.nbytes + eval_bytes
        self._table_bytes = 2 * value.nbytes + drift.nbytes + g.nbytes + state_cost.nbytes + nodes.nbytes + extra
        return value, sweeps, converged

    def plan(self, x, z_d, theta_hat):
        x = np.asarray(x, dtype=float)
        z_d = np.asarray(z_d, dtype=float)
        self.pairs_visited = 0
        self.blocks_bounded = 0
        self.evaluation_sweeps = 0
        value, sweeps, converged = self.value_function(z_d, theta_hat)
        system = self.problem.system
        row = x[None]
        best, arg, pairs = self._min_over_actions(
            value,
            row,
            np.ascontiguousarray(system.drift(row, theta_hat)),
            np.ascontiguousarray(system.input_matrix(row, theta_hat)),
            np.ascontiguousarray(self.problem.cost.state_part(row, z_d)),
            z_d,
            self._table,
        )
        self.pairs_visited += pairs
        u = self.actions[arg[0]].copy()
        nxt = system.step(row, u[None], theta_hat)[0]
        info = PlanInfo(sweeps, converged, 1, system.project(nxt), feasible=bool(np.isfinite(best[0])))
        info.extra["pairs_visited"] = self.pairs_visited
        info.extra["blocks_bounded"] = self.blocks_bounded
        info.extra["evaluation_sweeps"] = self.evaluation_sweeps
        return u, info
