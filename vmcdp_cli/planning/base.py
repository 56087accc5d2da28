"""The planner interface: ``plan(x, z_d, theta_hat) -> (u, PlanInfo)``, and the infeasible fallback every planner shares."""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.problem import Problem
from vmcdp_cli.planning.fallback import safe_fallback
from vmcdp_cli.planning.plan_info import PlanInfo


class Planner:
    """Base class: ``plan(x, z_d, theta_hat) -> (u, PlanInfo)``."""

    name = "planner"

    def __init__(self, problem: Problem):
        self.problem = problem
        self._table_bytes = 0

    @property
    def table_bytes(self) -> int:
        """Bytes of the arrays of the last plan that scale with the search space."""
        return int(self._table_bytes)

    @property
    def search_space_nodes(self) -> int:
        raise NotImplementedError

    def plan(self, x: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray) -> tuple[np.ndarray, PlanInfo]:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget warm-start state."""

    def infeasible_fallback(
        self, x: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray, sweeps: int, converged: bool,
        reference: np.ndarray | None = None,
    ) -> tuple[np.ndarray, PlanInfo]:  # fmt: skip
        """The control applied when the lookahead found no feasible candidate.

        The constraint-safe fallback of :func:`vmcdp_cli.planning.fallback.safe_fallback`: among admissible
        controls, the one whose nominal step crosses no constraint and makes the most progress
        toward ``z_d``; marked ``feasible = False``.

        Raises
        ------
        NoSafeControlError
            Every admissible control's nominal step crosses a constraint.
        """
        return safe_fallback(self.problem, x, z_d, theta_hat, sweeps, converged, reference)

    def warm_up(self, x: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray) -> None:
        """Trigger one-time costs (JIT compilation) so that they fall outside measurements.

        Runs compiled kernels once on the given inputs; the planner's state is left untouched.
        """
