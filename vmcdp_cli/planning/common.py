"""Pieces shared by the solvers: policy evaluation and the l-step lookahead.

Policy evaluation (eq. 8 and eq. 15)
------------------------------------
For a fixed policy the Bellman operator on a table of K nodes is affine,

    (T V)_i = min(c_i + sum_s w_is V[j_is], penalty),

where ``c_i`` is the stage cost at node i and ``(j_is, w_is)`` is the
interpolation stencil of the node's next state. Nodes at the target are pinned
to 0, nodes that violate a constraint to ``penalty``; a next state within
``reach_tol`` of the target contributes V = 0, one that leaves the grid (or
whose step crosses a constraint) contributes ``penalty``. Starting from
``V_0 = 0`` (Algorithm 1, line 2) or a warm start, the sweep ``V_j = T V_{j-1}``
stops when ``max |V_j - V_{j-1}| < tol`` or after ``max_sweeps``.

Lookahead (eq. 9 and eq. 16)
----------------------------
From the current state, the saturated ID policy is rolled out on the nominal
model toward each candidate planning point. The rollout for a candidate ends
once the state is within ``reach_tol`` of it (angle components wrapped; when the unsaturated control is
admissible and G is invertible, one step lands on it exactly). Its score is
the sum of the stage costs on the way plus V at the candidate; a candidate not
reached within ``max_steps`` steps, or whose path crosses a state constraint,
scores +inf.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.tracking import plan_distance


def evaluate_policy(
    stage_cost: np.ndarray,
    index: np.ndarray,
    weight: np.ndarray,
    next_terminal: np.ndarray,
    next_bad: np.ndarray,
    pinned_zero: np.ndarray,
    pinned_penalty: np.ndarray,
    penalty: float,
    tol: float,
    max_sweeps: int,
    initial: np.ndarray | None = None,
) -> tuple[np.ndarray, int, bool, int]:
    """Iterative policy evaluation on a fixed interpolation stencil.

    Parameters
    ----------
    stage_cost : ndarray, shape (K,)
    index, weight : ndarray, shape (K, S)
        Interpolation stencil of each node's next state.
    next_terminal, next_bad : ndarray of bool, shape (K,)
        Next state at the target (contributes 0) / off the grid or infeasible
        (contributes ``penalty``).
    pinned_zero, pinned_penalty : ndarray of bool, shape (K,)
        Nodes held at 0 (the target) and at ``penalty`` (infeasible).
    penalty, tol : float
    max_sweeps : int
    initial : ndarray, shape (K,), optional
        Warm start; zeros otherwise.

    Returns
    -------
    value : ndarray, shape (K,)
    sweeps : int
    converged : bool
    table_bytes : int
        Bytes of the per-node arrays used.
    """
    k, s = index.shape
    live = ~(next_terminal | next_bad | pinned_zero | pinned_penalty)
    w = np.where(live[:, None], weight, 0.0)
    transition = sp.csr_matrix((w.ravel(), index.ravel(), np.arange(0, k * s + 1, s)), shape=(k, k))
    base = stage_cost + np.where(next_bad, penalty, 0.0)
    value = np.zeros(k) if initial is None else np.array(initial, dtype=float)
    value[pinned_zero] = 0.0
    value[pinned_penalty] = penalty
    sweeps, converged = 0, False
    for sweeps in range(1, max_sweeps + 1):
        new = np.minimum(base + transition @ value, penalty)
        new[pinned_zero] = 0.0
        new[pinned_penalty] = penalty
        delta = float(np.max(np.abs(new - value))) if k else 0.0
        value = new
        if delta < tol:
            converged = True
            break
    table_bytes = (
        value.nbytes * 2
        + base.nbytes
        + transition.data.nbytes
        + transition.indices.nbytes
        + transition.indptr.nbytes
        + live.nbytes * 3
    )
    return value, sweeps, converged, table_bytes


def lookahead(
    problem: Problem,
    x0: np.ndarray,
    z_d: np.ndarray,
    theta_hat: np.ndarray,
    candidates: np.ndarray,
    candidate_values: np.ndarray,
    prune: bool | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Score every candidate state-to-reach by an l-step ID rollout (eq. 9 / eq. 16).

    Parameters
    ----------
    x0 : ndarray, shape (n,)
        Current state.
    z_d : ndarray, shape (k,)
        Command, in planning coordinates (the cost tracks it).
    candidates : ndarray, shape (K, k)
        Candidate planning points.
    candidate_values : ndarray, shape (K,)
        V at each candidate.
    prune : bool, optional
        Stop rollouts that an admissible lower bound shows cannot win (same argmin as the
        exhaustive search). Defaults to ``settings.lookahead_prune``; only applied when the
        stage cost is known to be non-negative.

    Returns
    -------
    score : ndarray, shape (K,)
        Rollout cost plus V at the candidate; +inf if not reached, infeasible or pruned.
    steps : ndarray of int, shape (K,)
        Steps l taken (the count at which the rollout stopped).
    """
    system, cost, cons = problem.system, problem.cost, problem.constraints
    settings = problem.settings
    k = candidates.shape[0]
    if prune is None:
        prune = settings.lookahead_prune
    prune = prune and cost.nonnegative and bool(np.all(candidate_values >= 0))
    score = np.zeros(k)
    steps = np.zeros(k, dtype=np.int64)
    reached = np.zeros(k, dtype=bool)
    x = np.broadcast_to(np.asarray(x0, dtype=float), (k, system.n)).copy()
    # A candidate already within reach of the current state is no state-to-reach (l would be 0):
    # its "rollout" would only hold position, and V there is the value of heading for z_d from
    # here, which the candidate z_d itself already scores. It is dropped unless it is z_d.
    here = plan_distance(system, candidates, system.project(np.asarray(x0, dtype=float))) <= settings.reach_tol
    at_command = plan_distance(system, candidates, z_d) <= settings.reach_tol
    active = np.flatnonzero(~(here & ~at_command))
    with np.errstate(over="ignore", invalid="ignore"):
        for step in range(1, settings.lookahead_max_steps + 1):
            xa = x[active]
            za = candidates[active]
            u, _ = system.id_control(xa, za, theta_hat)
            xn = system.step(xa, u, theta_hat)
            score[active] += cost.stage(xa, u, z_d, system.dt)
            steps[active] = step
            # a rollout that blows up (a saturated policy can diverge) is unreachable
            hit = ~np.all(np.isfinite(xn), axis=-1)
            if cons:
                hit |= cons.segment_violated(xa, xn)
            score[active[hit]] = np.inf
            x[active] = xn
            done = plan_distance(system, system.project(xn), za) <= settings.reach_tol
            reached[active[done & ~hit]] = True
            active = active[~(done | hit)]
            if prune and active.size and reached.any():
                # admissible bound: with non-negative stage costs an unfinished rollout ends at
                # score >= cost so far + V(candidate); one strictly above the best finished score
                # can neither win nor tie, so dropping it leaves the argmin unchanged
                best = np.min(score[reached] + candidate_values[reached])
                keep = score[active] + candidate_values[active] <= best
                score[active[~keep]] = np.inf
                active = active[keep]
            if active.size == 0:
                break
    score[~reached] = np.inf
    score[reached] += candidate_values[reached]
    return score, steps


def choose(score: np.ndarray) -> int | None:
    """Index of the best finite score (first on ties), or None if none is finite."""
    if not np.any(np.isfinite(score)):
        return None
    return int(np.argmin(score))


@dataclass
class IDPolicyStep:
    """One step of the saturated ID policy toward ``z_d`` from every node (eq. 8 / eq. 14)."""

    stage_cost: np.ndarray  # (K,)
    next_z: np.ndarray  # (K, k) planning coordinates of the next state
    next_terminal: np.ndarray  # (K,) next state within reach_tol of z_d
    node_infeasible: np.ndarray  # (K,) node violates a state constraint
    step_infeasible: np.ndarray  # (K,) the step crosses a state constraint


def id_policy_step(problem: Problem, node_z: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray) -> IDPolicyStep:
    """Apply the saturated ID law toward ``z_d`` once from each node (planning points ``node_z``)."""
    system, cons = problem.system, problem.constraints
    x_nodes = system.node_state(node_z, z_d)
    u, _ = system.id_control(x_nodes, z_d, theta_hat)
    x_next = system.step(x_nodes, u, theta_hat)
    next_z = system.project(x_next)
    terminal = plan_distance(system, next_z, z_d) <= problem.settings.reach_tol
    if cons:
        node_bad = cons.violated(x_nodes)
        step_bad = cons.segment_violated(x_nodes, x_next)
    else:
        node_bad = step_bad = np.zeros(len(node_z), dtype=bool)
    return IDPolicyStep(problem.cost.stage(x_nodes, u, z_d, system.dt), next_z, terminal, node_bad, step_bad)


def evaluate_id_policy(
    problem: Problem,
    step: IDPolicyStep,
    index: np.ndarray,
    weight: np.ndarray,
    inside: np.ndarray,
    at_target: np.ndarray,
    initial: np.ndarray | None,
) -> tuple[np.ndarray, int, bool, int]:
    """Policy evaluation (eq. 8 / eq. 15) of one ID policy step on its interpolation stencil.

    Maps the step's flags to :func:`evaluate_policy`: a step crossing a constraint or leaving
    the table is penalised, a next state at the target ends the chain, the target nodes are
    pinned to 0 and constraint-violating nodes to the penalty.
    """
    st = problem.settings
    return evaluate_policy(
        step.stage_cost,
        index,
        weight,
        next_terminal=step.next_terminal & ~step.step_infeasible,
        next_bad=~inside | step.step_infeasible,
        pinned_zero=at_target,
        pinned_penalty=step.node_infeasible & ~at_target,
        penalty=st.penalty,
        tol=st.tol,
        max_sweeps=st.max_sweeps,
        initial=initial,
    )
