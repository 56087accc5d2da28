"""The value function of VI, ID-VI or the PCP line of ID-VMC-VI, as a result object.

The planners compute it as bare tuples inside their planning step; :func:`value_function` asks a
fresh planner of the method (so no warm start of a running controller is disturbed) and returns a
:class:`ValueFunction`: the nodes it is defined on, the values, how the iteration ended, and what it
was computed for (the command, the parameter estimate, and for ID-VMC-VI the reference state and
the PCP values of the nodes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.methods import PAPER_NAMES
from vmcdp_cli.planning import make_planner

#: The methods with a value-function table (the baselines have none).
VALUE_FUNCTION_METHODS = PAPER_NAMES  # the paper's three; from the registry


@dataclass(frozen=True)
class ValueFunction:
    """``V`` on the nodes of a method's search space, for one command and one parameter estimate.

    Attributes
    ----------
    method : {"vi", "id-vi", "id-vmc-vi"}
    nodes : ndarray, shape (K, k)
        Where ``V`` is defined, in planning coordinates: the state-grid nodes (VI, ID-VI), or the
        PCP points ``z(v) = x_ref + v (z_d - x_ref)`` (ID-VMC-VI, eq. 11).
    values : ndarray, shape (K,)
        ``V`` at each node (eq. 4 for VI, eq. 8 for ID-VI, eq. 15 for ID-VMC-VI).
    sweeps : int
        Sweeps run.
    converged : bool
        Whether the sweeps met ``solver.tol`` before ``solver.max_sweeps``.
    command : ndarray, shape (k,)
        The state-to-reach ``z_d``.
    theta_hat : ndarray, shape (p,)
        The parameter estimate the model was evaluated with.
    reference : ndarray, shape (k,), or None
        ID-VMC-VI: the VMC reference state of the line.
    pcp : ndarray, shape (K,), or None
        ID-VMC-VI: the PCP value ``v`` of each node.
    """

    method: str
    nodes: np.ndarray
    values: np.ndarray
    sweeps: int
    converged: bool
    command: np.ndarray
    theta_hat: np.ndarray
    reference: np.ndarray | None = None
    pcp: np.ndarray | None = None

    def frame(self):
        """A pandas DataFrame: one row per node, columns ``z0..z{k-1}`` (and ``v`` for ID-VMC-VI), ``value``."""
        import pandas as pd

        data = {f"z{i}": self.nodes[:, i] for i in range(self.nodes.shape[1])}
        if self.pcp is not None:
            data["v"] = self.pcp
        data["value"] = self.values
        return pd.DataFrame(data)

    def argmin(self) -> np.ndarray:
        """The node of least value, shape (k,) (NaN and infinite values skipped)."""
        finite = np.where(np.isfinite(self.values), self.values, np.inf)
        return self.nodes[int(np.argmin(finite))]


def value_function(scenario, method: str, x: np.ndarray | None = None, command: np.ndarray | None = None,
                   theta_hat: np.ndarray | None = None) -> ValueFunction:  # fmt: skip
    """The value function of ``method`` on ``scenario`` toward ``command``.

    Parameters
    ----------
    scenario : Scenario
    method : {"vi", "id-vi", "id-vmc-vi"}
    x : ndarray, shape (n,), optional
        The state (ID-VMC-VI places its reference state from it); default the initial state.
    command : ndarray, shape (k,), optional
        The state-to-reach; default the config's command at t = 0.
    theta_hat : ndarray, shape (p,), optional
        The parameter estimate; default the initial estimate.

    Returns
    -------
    ValueFunction

    Raises
    ------
    ConfigError
        A method without a value-function table (the baselines).
    """
    if method not in VALUE_FUNCTION_METHODS:
        raise ConfigError.single("method", f"{method} has no value function table; choose from "
                                 f"{', '.join(VALUE_FUNCTION_METHODS)}")  # fmt: skip
    problem = scenario.problem
    system = problem.system
    x = np.asarray(scenario.initial_state if x is None else x, dtype=float)
    z_d = np.asarray(scenario.command(0.0) if command is None else command, dtype=float)
    theta = np.asarray(scenario.theta_initial if theta_hat is None else theta_hat, dtype=float)
    planner = make_planner(method, problem)
    if method == "id-vmc-vi":
        reference = np.asarray(problem.reference.reference(system.project(x), z_d), dtype=float)
        points, values, sweeps, converged = planner.value_function(reference, z_d, theta)
        return ValueFunction(method, np.asarray(points), np.asarray(values), int(sweeps), bool(converged), z_d,
                             theta.copy(), reference, np.asarray(planner.pcp_nodes, dtype=float).copy())  # fmt: skip
    values, sweeps, converged = planner.value_function(z_d, theta)
    return ValueFunction(method, np.asarray(planner.nodes), np.asarray(values), int(sweeps), bool(converged), z_d,
                         theta.copy())  # fmt: skip
