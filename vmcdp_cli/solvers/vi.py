"""Classical value iteration over the state grid x action grid (eq. 4-6).

Bellman operator (eq. 4)::

    V_{j+1}(x) = min_{u in A^m} { L(x, u) + V_j(F(x) + G(x) u) },   x in S^n

with V interpolated multilinearly at off-grid next states, ``V = penalty`` at
nodes that violate a constraint and for next states off the grid, V capped at
``penalty``, and ``V = 0`` at (and within ``reach_tol`` of) the target.
Stopping rule: ``max |V_{j+1} - V_j| < tol`` or ``max_sweeps``. The control is
the greedy action of eq. 6 at the current state.

Memory: the (state, action) pairs of a sweep are streamed in chunks of at most
``settings.chunk_bytes`` of working memory, so nothing of size D^(n+m) is ever
held; the tables are O(D^n) (V, its successor, F and G at the nodes). The
compiled kernel (``backend="numba"``, problems without state constraints)
visits the pairs one at a time and holds no chunk at all; the numpy path is
the reference it is tested against.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..problem import Problem
from .common import PlanInfo, Planner
from .kernels import vi_min_over_actions, vi_min_over_actions_const_g

def _bytes_per_pair(n: int) -> int:
    """Bytes of working memory per (state, action) pair inside one numpy chunk."""
    corners = 2**n
    return 8 * (3 * n + 2 * corners + 6)


class VIPlanner(Planner):
    name = "vi"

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
        self.control_cost = problem.cost.control_part(self.actions)
        self.cost_order = np.argsort(self.control_cost, kind="stable")
        self.actions_by_cost = self.actions[self.cost_order]
        self._value: np.ndarray | None = None

    @property
    def search_space_nodes(self) -> int:
        return self.problem.state_grid.size * self.problem.action_grid.size

    @property
    def pairs_per_chunk(self) -> int:
        return max(1, self.problem.settings.chunk_bytes // _bytes_per_pair(self.problem.system.n))

    def reset(self) -> None:
        self._value = None

    def warm_up(self, x, z_d, theta_hat) -> None:
        if self.problem.settings.backend != "numba":
            return
        n = self.problem.system.n
        one = np.zeros((1, n))
        args = (np.zeros(2**n), one, np.zeros(1), np.zeros(1))
        grid = (np.zeros(n), np.ones(n), np.full(n, 2, dtype=np.int64), np.ones(n, dtype=np.int64))
        vi_min_over_actions_const_g(args[0], one, one, args[2], args[3], *grid, np.zeros(n), 0.0, 1.0, 1.0)
        vi_min_over_actions(args[0], one, np.zeros((1, n, 1)), args[2], np.zeros((1, 1)), args[3], *grid,
                            np.zeros(n), 0.0, 1.0, 1.0)  # fmt: skip

    def _min_over_actions(self, value, x_rows, drift_rows, g_rows, state_cost_rows, z_d):
        """min_u {L + V(next)} and its argmin for a block of states, streaming the actions.

        Returns
        -------
        best : ndarray, shape (C,)
        best_action : ndarray of int, shape (C,)
        """
        prob = self.problem
        grid, st, cons = prob.state_grid, prob.settings, prob.constraints
        dt = prob.system.dt
        if st.backend == "numba" and not cons and g_rows.shape[0] > 0 and np.all(g_rows == g_rows[:1]):
            # state-independent G (Example 1): precompute G u_a once, scan actions by increasing cost
            disp = self.actions_by_cost @ g_rows[0].T
            best, arg = vi_min_over_actions_const_g(
                value, drift_rows, disp, state_cost_rows, self.control_cost[self.cost_order], grid.lower,
                grid.spacing, np.asarray(grid.nodes, dtype=np.int64), grid.strides, z_d, st.reach_tol, st.penalty, dt,
            )  # fmt: skip
            return best, self.cost_order[arg]
        if st.backend == "numba" and not cons:
            return vi_min_over_actions(
                value, drift_rows, g_rows, state_cost_rows, self.actions, self.control_cost, grid.lower,
                grid.spacing, np.asarray(grid.nodes, dtype=np.int64), grid.strides, z_d, st.reach_tol, st.penalty, dt,
            )  # fmt: skip
        c = x_rows.shape[0]
        best = np.full(c, np.inf)
        best_action = np.zeros(c, dtype=np.int64)
        a_chunk = min(len(self.actions), self.pairs_per_chunk)
        for a0 in range(0, len(self.actions), a_chunk):
            acts = self.actions[a0 : a0 + a_chunk]
            nxt = drift_rows[:, None, :] + np.einsum("cij,aj->cai", g_rows, acts)
            future = grid.interpolate(value, nxt, outside=st.penalty)
            future = np.where(np.linalg.norm(nxt - z_d, axis=-1) <= st.reach_tol, 0.0, future)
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
        return best, best_action

    def value_function(self, z_d: np.ndarray, theta_hat: np.ndarray) -> tuple[np.ndarray, int, bool]:
        """Eq. 4 iterated to the stopping rule; returns (V (K,), sweeps, converged)."""
        prob = self.problem
        system, st = prob.system, prob.settings
        nodes = self.nodes
        drift = system.drift(nodes, theta_hat)
        g = np.ascontiguousarray(system.input_matrix(nodes, theta_hat))
        state_cost = prob.cost.state_part(nodes, z_d)
        at_target = np.linalg.norm(nodes - z_d, axis=-1) <= st.reach_tol
        infeasible = prob.constraints.violated(nodes) & ~at_target if prob.constraints else np.zeros(len(nodes), bool)
        value = np.zeros(len(nodes)) if (self._value is None or not st.warm_start) else self._value.copy()
        value[at_target] = 0.0
        value[infeasible] = st.penalty
        compiled = st.backend == "numba" and not prob.constraints
        rows = len(nodes) if compiled else max(1, self.pairs_per_chunk // len(self.actions))
        sweeps, converged = 0, False
        for sweeps in range(1, st.max_sweeps + 1):
            new = np.empty_like(value)
            for r0 in range(0, len(nodes), rows):
                sl = slice(r0, r0 + rows)
                new[sl] = self._min_over_actions(value, nodes[sl], drift[sl], g[sl], state_cost[sl], z_d)[0]
            new = np.minimum(new, st.penalty)
            new[at_target] = 0.0
            new[infeasible] = st.penalty
            delta = float(np.max(np.abs(new - value)))
            value = new
            if delta < st.tol:
                converged = True
                break
        self._value = value
        self._table_bytes = 2 * value.nbytes + drift.nbytes + g.nbytes + state_cost.nbytes + nodes.nbytes
        return value, sweeps, converged

    def plan(self, x, z_d, theta_hat):
        x = np.asarray(x, dtype=float)
        z_d = np.asarray(z_d, dtype=float)
        value, sweeps, converged = self.value_function(z_d, theta_hat)
        system = self.problem.system
        row = x[None]
        best, arg = self._min_over_actions(
            value,
            row,
            system.drift(row, theta_hat),
            np.ascontiguousarray(system.input_matrix(row, theta_hat)),
            self.problem.cost.state_part(row, z_d),
            z_d,
        )
        u = self.actions[arg[0]].copy()
        nxt = system.step(row, u[None], theta_hat)[0]
        return u, PlanInfo(sweeps, converged, 1, system.project(nxt), feasible=bool(np.isfinite(best[0])))
