"""ID-VMC-VI: ID value iteration over the 1-D path control parameter (PCP) of the VMC line.

Candidate states lie on ``z(v) = z_ref + v (z_d - z_ref)`` (eq. 11) for the PCP
nodes ``v`` in ``[0, v_max]``. Bellman operator (eq. 15)::

    V_j(v) = L(x(v), pi(x(v), z_d)) + V_{j-1}(v+),   v+ = v(F + G sat(pi))   (eq. 12)

with V interpolated linearly over v and the stopping rule of
:func:`~vmcdp_cli.planning.common.evaluate_policy`. The PCP-to-go comes from the
l-step lookahead of eq. 16 over the PCP nodes, and the control is eq. 18,
``u = sat(pi(x, z(v*)))``. When the reference state coincides with the target
the line is degenerate and the ID law is applied toward ``z_d`` directly.
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.pcp import DEGENERATE_LENGTH, pcp_parameter, pcp_point
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.tracking import plan_angles, plan_difference, plan_distance
from vmcdp_cli.planning.base import PlanInfo, Planner
from vmcdp_cli.planning.common import choose, evaluate_id_policy, id_policy_step, lookahead
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, compile_guard, supports_fast_path


class IDVMCVIPlanner(Planner):
    name = "id-vmc-vi"

    def __init__(self, problem: Problem):
        super().__init__(problem)
        self.pcp_nodes = problem.pcp_values()
        self.pcp_grid = Grid.uniform([0.0], [problem.v_max], problem.pcp_nodes)
        self._value: np.ndarray | None = None
        self.fast = CompiledModel(problem) if supports_fast_path(problem) else None
        self.path = "compiled" if self.fast is not None else "numpy"
        self._zeros = np.zeros(len(self.pcp_nodes))
        self._v_max = float(problem.v_max)
        self._angles = plan_angles(problem.system)  # the VMC line takes the short way round these

    def warm_up(self, x, z_d, theta_hat) -> None:
        if self.fast is not None:
            x = np.asarray(x, dtype=float)
            z_d = np.asarray(z_d, dtype=float)
            # any reference away from z_d compiles (or loads) the kernel; the result is discarded
            with compile_guard(self):
                self.fast.vmc_plan(x, z_d, z_d + 1.0, np.asarray(theta_hat, float), self.pcp_nodes,
                                   float(self.problem.v_max), np.zeros(len(self.pcp_nodes)))  # fmt: skip

    @property
    def search_space_nodes(self) -> int:
        return self.problem.pcp_nodes

    def reset(self) -> None:
        self._value = None

    def value_function(self, reference_state, z_d, theta_hat) -> tuple[np.ndarray, np.ndarray, int, bool]:
        """Eq. 15 over the PCP nodes; returns (points z(v) (K, k), V (K,), sweeps, converged)."""
        prob, st = self.problem, self.problem.settings
        points = pcp_point(self.pcp_nodes, reference_state, z_d, self._angles)
        step = id_policy_step(self.problem, points, z_d, theta_hat)
        v_next = pcp_parameter(step.next_z, reference_state, z_d, self._angles, near=self.pcp_nodes)
        index, weight, inside = self.pcp_grid.stencil(v_next[:, None])
        at_target = plan_distance(self.problem.system, points, z_d) <= st.reach_tol
        initial = self._value if (st.warm_start and self._value is not None) else None
        value, sweeps, converged, nbytes = evaluate_id_policy(prob, step, index, weight, inside, at_target, initial)
        self._value = value
        self._table_bytes = nbytes + self.pcp_nodes.nbytes + points.nbytes
        return points, value, sweeps, converged

    def plan(self, x, z_d, theta_hat):
        x = np.asarray(x, dtype=float)
        z_d = np.asarray(z_d, dtype=float)
        sysm = self.problem.system
        reference_state = np.asarray(self.problem.reference.reference(sysm.project(x), z_d), dtype=float)
        if self.fast is not None:  # the kernel tells a degenerate line itself
            return self._plan_compiled(x, z_d, np.asarray(theta_hat, float), reference_state)
        gap = z_d - reference_state
        if self._angles:
            gap = plan_difference(sysm, z_d, reference_state)
        if float(gap @ gap) <= DEGENERATE_LENGTH**2:  # is_degenerate without its norm call
            u, _ = sysm.id_control(x[None], z_d, theta_hat)
            return u[0], self._degenerate_info(z_d, reference_state)
        points, value, sweeps, converged = self.value_function(reference_state, z_d, theta_hat)
        score, steps = lookahead(self.problem, x, z_d, theta_hat, points, value)
        best = choose(score)
        if best is None:
            return self.infeasible_fallback(x, z_d, theta_hat, sweeps, converged, reference=reference_state)
        u = sysm.id_control(x[None], points[best], theta_hat)[0][0]
        return u, PlanInfo(
            sweeps, converged, int(steps[best]), points[best].copy(), pcp=float(self.pcp_nodes[best]),
            reference=np.asarray(reference_state, float).copy(),
        )

    @staticmethod
    def _degenerate_info(z_d, reference_state) -> PlanInfo:
        return PlanInfo(0, True, 1, z_d.copy(), pcp=1.0, degenerate=True, reference=reference_state)

    def _plan_compiled(self, x, z_d, theta_hat, reference_state):
        """The whole step (eq. 15, eq. 16, eq. 18, or the degenerate line's ID step) in one compiled call."""
        st = self.problem.settings
        initial = self._value if (st.warm_start and self._value is not None) else self._zeros
        u, best, target, value, sweeps, converged, steps = self.fast.vmc_plan(
            x, z_d, reference_state, theta_hat, self.pcp_nodes, self._v_max, initial
        )
        if best == -2:
            return u, self._degenerate_info(z_d, reference_state)
        self._value = value
        # V and its successor, the points, and the kernel's per-node cost, stencil and status arrays
        self._table_bytes = value.nbytes * 2 + value.nbytes * len(z_d) + self.pcp_nodes.nbytes + len(value) * (8 * 4)
        if best < 0:
            return self.infeasible_fallback(x, z_d, theta_hat, sweeps, converged, reference=reference_state)
        return u, PlanInfo(
            sweeps, converged, int(steps), target, pcp=float(self.pcp_nodes[best]), reference=reference_state.copy(),
        )  # fmt: skip
