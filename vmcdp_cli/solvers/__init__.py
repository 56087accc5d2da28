"""The planners behind one dispatcher.

``make_planner(method, problem)`` returns a planner with
``plan(x, z_d, theta_hat) -> (u, PlanInfo)`` for ``method`` in
``"vi"`` (eq. 4-6), ``"id-vi"`` (eq. 8-10) or ``"id-vmc-vi"`` (eq. 11-18), or one of
the baselines outside the paper: ``"lqr"`` (Riccati feedback about the command) and
``"nmpc"`` (multiple shooting on CasADi + IPOPT, an optional extra).
"""

from __future__ import annotations

from ..errors import ConfigError
from ..problem import Problem
from .common import PlanInfo, Planner
from .id_vi import IDVIPlanner
from .id_vmc_vi import IDVMCVIPlanner
from .lqr import LQRPlanner
from .nmpc import NMPCPlanner
from .vi import VIPlanner

PLANNERS: dict[str, type[Planner]] = {
    "vi": VIPlanner,
    "id-vi": IDVIPlanner,
    "id-vmc-vi": IDVMCVIPlanner,
    "lqr": LQRPlanner,
    "nmpc": NMPCPlanner,
}
METHODS = tuple(PLANNERS)
#: Methods outside the paper, compared against it (no paper column in the tables).
BASELINES = ("lqr", "nmpc")


def method_unavailable(method: str, system, cost, constraints) -> str | None:
    """Why ``method`` cannot be used on this system, cost and constraints (a missing
    optional package, a cost it cannot express), or None. Only the baselines have such limits."""
    check = getattr(PLANNERS.get(method), "unavailable", None)
    return check(system, cost, constraints) if check else None


def make_planner(method: str, problem: Problem) -> Planner:
    """Build the planner for ``method``; raises ConfigError for an unknown name."""
    try:
        cls = PLANNERS[method]
    except KeyError:
        raise ConfigError.single("methods", f"unknown method {method!r}; choose from {', '.join(METHODS)}") from None
    return cls(problem)


__all__ = ["BASELINES", "METHODS", "PLANNERS", "PlanInfo", "Planner", "make_planner", "method_unavailable"]
