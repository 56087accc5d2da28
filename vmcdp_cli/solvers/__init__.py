"""The three planners behind one dispatcher.

``make_planner(method, problem)`` returns a planner with
``plan(x, z_d, theta_hat) -> (u, PlanInfo)`` for ``method`` in
``"vi"`` (eq. 4-6), ``"id-vi"`` (eq. 8-10) or ``"id-vmc-vi"`` (eq. 11-18).
"""

from __future__ import annotations

from ..errors import ConfigError
from ..problem import Problem
from .common import PlanInfo, Planner
from .id_vi import IDVIPlanner
from .id_vmc_vi import IDVMCVIPlanner
from .vi import VIPlanner

PLANNERS: dict[str, type[Planner]] = {
    "vi": VIPlanner,
    "id-vi": IDVIPlanner,
    "id-vmc-vi": IDVMCVIPlanner,
}
METHODS = tuple(PLANNERS)


def make_planner(method: str, problem: Problem) -> Planner:
    """Build the planner for ``method``; raises ConfigError for an unknown name."""
    try:
        cls = PLANNERS[method]
    except KeyError:
        raise ConfigError.single("methods", f"unknown method {method!r}; choose from {', '.join(METHODS)}") from None
    return cls(problem)


__all__ = ["METHODS", "PLANNERS", "PlanInfo", "Planner", "make_planner"]
