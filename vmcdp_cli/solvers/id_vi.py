"""ID-VI: value iteration with the action search replaced by the inverse-dynamics policy.

Bellman operator (eq. 8), over the n-D (planning) state grid::

    V_j(z) = L(x(z), pi(x(z), z_d)) + V_{j-1}(z+),   z+ = F + G sat(pi)

with V interpolated multilinearly at off-grid ``z+`` and the stopping rule of
:func:`~vmcdp_cli.solvers.common.evaluate_policy`. The state-to-reach is then
chosen by the l-step lookahead of eq. 9 over every grid node, and the control
is eq. 10, ``u = sat(pi(x, z*))``.
"""

from __future__ import annotations

import numpy as np

from ..problem import Problem
from .common import PlanInfo, Planner, choose, evaluate_id_policy, id_policy_step, lookahead
from .fastpath import CompiledModel, fast_lookahead, supports_fast_path


class IDVIPlanner(Planner):
    name = "id-vi"

    def __init__(self, problem: Problem):
        super().__init__(problem)
        self.nodes = problem.state_grid.points()
        self._value: np.ndarray | None = None
        self.fast = CompiledModel(problem) if supports_fast_path(problem) else None

    def warm_up(self, x, z_d, theta_hat) -> None:
        if self.fast is not None:
            x = np.asarray(x, dtype=float)
            fast_lookahead(self.fast, self.problem, x, z_d, theta_hat, np.asarray(z_d, float)[None], np.zeros(1))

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
        at_target = np.linalg.norm(self.nodes - z_d, axis=-1) <= st.reach_tol
        initial = self._value if (st.warm_start and self._value is not None) else None
        value, sweeps, converged, nbytes = evaluate_id_policy(prob, step, index, weight, inside, at_target, initial)
        self._value = value
        self._table_bytes = nbytes + self.nodes.nbytes
        return value, sweeps, converged

    def plan(self, x, z_d, theta_hat):
        x = np.asarray(x, dtype=float)
        z_d = np.asarray(z_d, dtype=float)
        value, sweeps, converged = self.value_function(z_d, theta_hat)
        if self.fast is not None:
            score, steps = fast_lookahead(self.fast, self.problem, x, z_d, theta_hat, self.nodes, value)
        else:
            score, steps = lookahead(self.problem, x, z_d, theta_hat, self.nodes, value)
        best = choose(score)
        sysm = self.problem.system
        if best is None:
            return self.infeasible_fallback(x, z_d, theta_hat, sweeps, converged)
        target = self.nodes[best]
        u, _ = sysm.id_control(x[None], target, theta_hat)
        return u[0], PlanInfo(sweeps, converged, int(steps[best]), target.copy())
