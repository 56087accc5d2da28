"""Evaluation sweeps of a fixed greedy policy for classical VI's modified policy iteration (issue 30).

Modified policy iteration (Puterman, *Markov Decision Processes*, Sec. 6.5) alternates

* an **improvement sweep**: the full Bellman operator of eq. 4, ``V <- T V``, whose exact minimum
  over the actions (branch and bound or the exhaustive scan) also gives the greedy action
  ``pi(x_i)`` at every node; and
* a few **evaluation sweeps** of that fixed policy, ``V <- T_pi V`` with

      (T_pi V)_i = min(T (l_x(x_i) + l_u(u_pi(i))) + V(F_i + G_i u_pi(i)), penalty),

  which need no action search: the next state of each node is fixed, so the sweep is one
  interpolation per node, a sparse matrix-vector product on the interpolation stencil
  (:func:`.common.evaluate_policy`, the routine of ID-VI's eq. 8).

The successor rules are those of the improvement sweep (:meth:`.vi.VIPlanner._min_over_actions`):
a next state within ``reach_tol`` of the command contributes 0, one off the grid contributes
``penalty``, and a step whose segment crosses a state constraint contributes ``penalty`` (this
overrides the target rule, as on the numpy path); nodes at the target are pinned to 0 and nodes
that violate a constraint to ``penalty``.

Memory: the stencil holds ``2^n`` indices and weights per node, O(D^n); nothing of size D^(n+m).
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.tracking import plan_distance
from vmcdp_cli.planning.common import evaluate_policy


def greedy_next_states(drift: np.ndarray, g: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """``F_i + G_i u_i`` at every node, shape (K, n).

    Parameters
    ----------
    drift : ndarray, shape (K, n)
    g : ndarray, shape (K, n, m), or (1, n, m) for a G shared by every node
    controls : ndarray, shape (K, m)
        The greedy control of each node.
    """
    if g.shape[0] == 1:
        return drift + controls @ g[0].T
    return drift + np.einsum("kij,kj->ki", g, controls)


def evaluate_greedy_policy(
    problem: Problem,
    nodes: np.ndarray,
    drift: np.ndarray,
    g: np.ndarray,
    state_cost: np.ndarray,
    actions: np.ndarray,
    control_cost: np.ndarray,
    greedy: np.ndarray,
    z_d: np.ndarray,
    at_target: np.ndarray,
    infeasible: np.ndarray,
    value: np.ndarray,
    max_sweeps: int,
) -> tuple[np.ndarray, int, int]:
    """Up to ``max_sweeps`` sweeps ``V <- T_pi V`` of the greedy policy ``pi`` from ``value``.

    Stops earlier once a sweep changes V by less than ``settings.tol`` (the policy's value is then
    reached to the tolerance of the stopping rule).

    Parameters
    ----------
    nodes, drift : ndarray, shape (K, n)
    g : ndarray, shape (K, n, m) or (1, n, m)
    state_cost : ndarray, shape (K,)
        ``l_x`` at the nodes.
    actions : ndarray, shape (A, m); control_cost : ndarray, shape (A,)
    greedy : ndarray of int, shape (K,)
        Action index of the policy at every node (the improvement sweep's argmin).
    z_d : ndarray, shape (n,)
    at_target, infeasible : ndarray of bool, shape (K,)
        Nodes pinned to 0 and to ``penalty``.
    value : ndarray, shape (K,)
        Start of the sweeps (the improvement sweep's result).
    max_sweeps : int

    Returns
    -------
    value : ndarray, shape (K,)
    sweeps : int
        Evaluation sweeps run (0 when ``max_sweeps`` is 0).
    table_bytes : int
        Bytes of the stencil and flags.
    """
    if max_sweeps <= 0 or len(nodes) == 0:
        return value, 0, 0
    st, grid, cons = problem.settings, problem.state_grid, problem.constraints
    nxt = greedy_next_states(drift, g, actions[greedy])
    index, weight, inside = grid.stencil(nxt)
    reached = plan_distance(problem.system, nxt, z_d) <= st.reach_tol
    crossed = cons.segment_violated(nodes, nxt) if cons else np.zeros(len(nodes), dtype=bool)
    stage = problem.system.dt * (state_cost + control_cost[greedy])
    out, sweeps, _, nbytes = evaluate_policy(
        stage, index, weight,
        next_terminal=reached & ~crossed,
        next_bad=(~inside & ~reached) | crossed,
        pinned_zero=at_target,
        pinned_penalty=infeasible,
        penalty=st.penalty,
        tol=st.tol,
        max_sweeps=int(max_sweeps),
        initial=value,
    )  # fmt: skip
    return out, sweeps, nbytes + index.nbytes + weight.nbytes + nxt.nbytes
