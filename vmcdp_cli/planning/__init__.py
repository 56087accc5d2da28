"""The planners behind one dispatcher.

``make_planner(method, problem)`` returns a planner with
``plan(x, z_d, theta_hat) -> (u, PlanInfo)`` for ``method`` in
``"vi"`` (eq. 4-6), ``"id-vi"`` (eq. 8-10) or ``"id-vmc-vi"`` (eq. 11-18), or one of
the baselines outside the paper: ``"lqr"`` (Riccati feedback about the command),
``"nmpc"`` (multiple shooting on CasADi, solved by ``nmpc.solver``: IPOPT by default),
``"nmpc-fatrop"`` (the same NLP solved by FATROP) and ``"nmpc-rti"`` (real-time iteration,
one Gauss-Newton SQP step per planning step); CasADi is an optional extra.
The names, labels and order come from the registry :data:`vmcdp_cli.methods.METHOD_TABLE`.
"""

from __future__ import annotations

from importlib import import_module

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.methods import BASELINE_NAMES, METHOD_NAMES, METHOD_TABLE, nmpc_solver_of
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.planning.base import PlanInfo, Planner


def _planner_class(path: str) -> type[Planner]:
    module, cls = path.split(":")
    return getattr(import_module(f"{__name__}.{module}"), cls)


PLANNERS: dict[str, type[Planner]] = {row.name: _planner_class(row.planner) for row in METHOD_TABLE}
METHODS = METHOD_NAMES
#: Methods outside the paper, compared against it (no paper column in the tables).
BASELINES = BASELINE_NAMES
#: The planner class of each ``nmpc.solver`` (what method ``nmpc`` runs with).
NMPC_SOLVER_PLANNERS: dict[str, type[Planner]] = {
    "ipopt": PLANNERS["nmpc"], "fatrop": PLANNERS["nmpc-fatrop"], "sqp_rti": PLANNERS["nmpc-rti"],
}  # fmt: skip


def method_unavailable(method: str, system, cost, constraints) -> str | None:
    """Why ``method`` cannot be used on this system, cost and constraints (a missing
    optional package, a cost it cannot express), or None. Only the baselines have such limits."""
    check = getattr(PLANNERS.get(method), "unavailable", None)
    return check(system, cost, constraints) if check else None


def planner_class(method: str, problem: Problem) -> type[Planner]:
    """The class that runs ``method`` on ``problem`` (for ``nmpc``: the one of ``nmpc.solver``)."""
    try:
        cls = PLANNERS[method]
    except KeyError:
        raise ConfigError.single("methods", f"unknown method {method!r}; choose from {', '.join(METHODS)}") from None
    solver = nmpc_solver_of(method, problem.nmpc.solver)
    return cls if solver is None else NMPC_SOLVER_PLANNERS[solver]


def make_planner(method: str, problem: Problem) -> Planner:
    """Build the planner for ``method``; raises ConfigError for an unknown name."""
    planner = planner_class(method, problem)(problem)
    planner.name = method
    return planner


__all__ = [
    "BASELINES", "METHODS", "NMPC_SOLVER_PLANNERS", "PLANNERS", "PlanInfo", "Planner", "make_planner",
    "method_unavailable", "planner_class",
]  # fmt: skip
