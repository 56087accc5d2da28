"""ID-VI: value iteration with the action search replaced by the inverse-dynamics policy.

Bellman operator (eq. 8), over the n-D (planning) state grid::

    V_j(z) = L(x(z), pi(x(z), z_d)) + V_{j-1}(z+),   z+ = F + G sat(pi)

with V interpolated multilinearly at off-grid ``z+`` and the stopping rule of
:func:`~vmcdp_cli.planning.common.evaluate_policy`. The state-to-reach is then
chosen by the l-step lookahead of eq. 9 over every grid node, and the control
is eq. 10, ``u = sat(pi(x, z*))``.

A command that is not a grid node is a candidate too (with V = 0, as the target), as the
command is for ID-VMC-VI (its PCP node v = 1): otherwise the state can only be steered to
nodes around the command and chatters between them (issue 19 item 8).
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.tracking import plan_distance
from vmcdp_cli.planning.base import PlanInfo, Planner
from vmcdp_cli.planning.common import choose, evaluate_id_policy, id_policy_step, lookahead
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, compile_guard, supports_fast_path


class IDVIPlanner(Planner):
    name = "id-vi"

    def __init__(self, problem: Problem):
        super().__init__(problem)
        self.nodes = problem.state_grid.points()
        self._value: np.ndarray | None = None
        self.fast = CompiledModel(problem) if supports_fast_path(problem) else None
        self.path = "compiled" if self.fast is not None else "numpy"
        self._zeros = np.zeros(len(self.nodes))

    def warm_up(self, x, z_d, theta_hat) -> None:
        if self.fast is not None:
            # a one-node grid compiles (or loads) the kernel; the result is discarded
            z_d = np.asarray(z_d, dtype=float)
            with compile_guard(self):
                self.fast.id_vi_plan(np.asarray(x, float), z_d, np.asarray(theta_hat, float), self.nodes[:1],
                                     self.problem.state_grid, np.zeros(1), True)  # fmt: skip

    @property
    def search_space_nodes(self) -> int:
        return self.problem.state_grid.size

    def reset(self) -> None:
        self._value = None

    def value_function(self, z_d: np.ndarray, theta_hat: np.ndarray) -> tuple[np.ndarray, int, bool]:
        """Policy evaluation of eq. 8; returns (V of shape (K,), sweeps, converged)."""
        prob, grid, st = self.problem, self.problem.state_grid, self.problem.settings
        step = id_policy_step(prob, self.nodes, z_d, theta_hat)
        index, weight, inside = grid.stencil(step.next_z)
        at_target = plan_distance(prob.system, self.nodes, z_d) <= st.reach_tol
        initial = self._value if (st.warm_start and self._value is not None) else None
        value, sweeps, converged, nbytes = evaluate_id_policy(prob, step, index, weight, inside, at_target, initial)
        self._value = value
        self._table_bytes = nbytes + self.nodes.nbytes
        return value, sweeps, converged

    def plan(self, x, z_d, theta_hat):
        x = np.asarray(x, dtype=float)
        z_d = np.asarray(z_d, dtype=float)
        if self.fast is not None:
            return self._plan_compiled(x, z_d, np.asarray(theta_hat, float))
        value, sweeps, converged = self.value_function(z_d, theta_hat)
        cands, values = self.nodes, value
        if self._command_off_grid(z_d):
            cands, values = np.vstack([self.nodes, z_d[None]]), np.append(value, 0.0)
        score, steps = lookahead(self.problem, x, z_d, theta_hat, cands, values)
        best = choose(score)
        sysm = self.problem.system
        if best is None:
            return self.infeasible_fallback(x, z_d, theta_hat, sweeps, converged)
        target = cands[best]
        u, _ = sysm.id_control(x[None], target, theta_hat)
        return u[0], PlanInfo(sweeps, converged, int(steps[best]), target.copy())

    def _plan_compiled(self, x, z_d, theta_hat):
        """The whole step (eq. 8, eq. 9, eq. 10) in one compiled call."""
        st = self.problem.settings
        initial = self._value if (st.warm_start and self._value is not None) else self._zeros
        u, best, value, sweeps, converged, steps = self.fast.id_vi_plan(
            x, z_d, theta_hat, self.nodes, self.problem.state_grid, initial, self._command_off_grid(z_d)
        )
        self._value = value
        # V, its successor, the stage-cost base, the cell index and fractions, and three flags per node
        self._table_bytes = len(value) * (8 * 4 + 8 * self.nodes.shape[1] + 3) + self.nodes.nbytes
        if best < 0:
            return self.infeasible_fallback(x, z_d, theta_hat, sweeps, converged)
        target = z_d.copy() if best == len(self.nodes) else self.nodes[best].copy()
        return u, PlanInfo(sweeps, converged, int(steps), target)

    def _command_off_grid(self, z_d: np.ndarray) -> bool:
        """Whether no grid node lies within ``reach_tol`` of the command (then it is a candidate itself)."""
        grid = self.problem.state_grid
        return bool(plan_distance(self.problem.system, grid.nearest_node(z_d), z_d) > self.problem.settings.reach_tol)
