"""The constraint-safe fallback: the control applied when the lookahead found no feasible candidate.

Admissible controls, in this order of preference on ties:

1. the saturated ID law toward the command;
2. the saturated ID law toward each node of the state grid around the current
   planning point (the 3^k block of nodes nearest to it, for k <= 4);
3. a small action set on the control box (the configured ``action_grid`` when it
   has at most :data:`MAX_ACTIONS` nodes, else 5, 3 or 2 values per control);
4. holding: the ID law toward the current planning point.

Every control's nominal step ``F(x, theta_hat) + G(x, theta_hat) u`` is checked
against every state constraint along the segment from ``x``; controls whose step
crosses one, or is non-finite, are dropped. (When the true plant has already
left a constraint's set, a step counts as safe for it when it reduces the
violation depth: ``CircleObstacle.depth``, ``StateBox.depth``.) *Progress* is the decrease of the
distance to go (:func:`distance_to_go`): the length, over the tracked planning
coordinates, of the path from the planning point to the command via the
reference that :func:`vmcdp_cli.model.reference.clear_reference` would choose there,
so around a circular obstacle that blocks the straight line, and the straight
distance when nothing blocks it. The safe control with the largest progress is
applied (it may be negative: the least retreat). When no control is safe,
:class:`NoSafeControlError` names the constraints the controls cross.
"""

from __future__ import annotations

import itertools

import numpy as np

from vmcdp_cli.errors import SimulationError
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.reference import clear_reference
from vmcdp_cli.model.tracking import cost_tracked_dims, tracking_error
from vmcdp_cli.planning.plan_info import PlanInfo

#: Largest action set tried by the fallback.
MAX_ACTIONS = 4096


class NoSafeControlError(SimulationError):
    """No admissible control keeps the nominal step clear of the state constraints.

    Attributes
    ----------
    constraints : list of str
        Names of the constraints crossed, for each, by at least one control tried.
    """

    def __init__(self, constraints: list[str]):
        self.constraints = list(constraints)
        super().__init__(
            "no admissible control keeps the nominal next step clear of " + ", ".join(self.constraints)
        )


def box_actions(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """A uniform action set on the control box with at most :data:`MAX_ACTIONS` entries, shape (M, m)."""
    m = len(lower)
    for per_axis in (5, 3, 2):
        if per_axis**m <= MAX_ACTIONS:
            return Grid.uniform(lower, upper, per_axis).points()
    return np.vstack([lower, upper, (np.asarray(lower) + np.asarray(upper)) / 2.0])


def neighbour_nodes(grid: Grid, z: np.ndarray) -> np.ndarray:
    """The block of up to 3^k grid nodes around the node nearest ``z``, shape (N, k); empty for k > 4."""
    k = grid.ndim
    if k > 4:
        return np.zeros((0, k))
    shape = np.asarray(grid.nodes)
    centre = np.clip(np.rint((np.asarray(z, dtype=float) - grid.lower) / grid.spacing), 0, shape - 1)
    offsets = np.asarray(list(itertools.product((-1, 0, 1), repeat=k)), dtype=float)
    idx = centre + offsets
    idx = idx[np.all((idx >= 0) & (idx < shape), axis=-1)]
    return grid.lower + idx * grid.spacing


def distance_to_go(problem: Problem, z: np.ndarray, z_d: np.ndarray, dims: tuple[int, ...]) -> np.ndarray:
    """Length of the path from each planning point to the command, around blocking obstacles.

    Parameters
    ----------
    z : ndarray, shape (N, k)
    z_d : ndarray, shape (k,)
    dims : tuple of int
        Tracked planning coordinates (:func:`vmcdp_cli.model.tracking.cost_tracked_dims`).

    Returns
    -------
    ndarray, shape (N,)
        ``|z - ref| + |ref - z_d|`` over ``dims``, with ``ref`` the clear reference of ``z``
        (``ref = z`` when the straight line is clear).
    """
    system, rule = problem.system, problem.reference
    z = np.atleast_2d(np.asarray(z, dtype=float))
    direct = tracking_error(system, z, z_d, dims)
    obstacles = getattr(rule, "obstacles", ())
    if not obstacles:
        return direct
    out = direct.copy()
    for i, zi in enumerate(z):
        ref = clear_reference(zi, z_d, obstacles, getattr(rule, "margin", 0.0))
        if ref is not zi:
            out[i] = tracking_error(system, zi, ref, dims) + tracking_error(system, ref, z_d, dims)
    return out


def candidate_controls(problem: Problem, x: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Admissible controls of the fallback in preference order; returns (controls (M, m), labels)."""
    system = problem.system
    x1 = np.asarray(x, dtype=float)[None]
    z_here = system.project(x1[0])
    controls = [system.id_control(x1, z_d, theta_hat)[0]]
    labels = ["id-law to command"]
    nodes = neighbour_nodes(problem.state_grid, z_here)
    if len(nodes):
        xs = np.repeat(x1, len(nodes), axis=0)
        controls.append(system.id_control(xs, nodes, theta_hat)[0])
        labels += ["id-law to node"] * len(nodes)
    grid = problem.action_grid
    actions = grid.points() if grid is not None and grid.size <= MAX_ACTIONS else box_actions(system.u_lower, system.u_upper)
    controls.append(system.saturate(actions))
    labels += ["action set"] * len(actions)
    controls.append(system.id_control(x1, z_here, theta_hat)[0])
    labels.append("hold")
    return np.vstack(controls), labels


def safe_fallback(
    problem: Problem, x: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray, sweeps: int, converged: bool,
    reference: np.ndarray | None = None,
) -> tuple[np.ndarray, PlanInfo]:  # fmt: skip
    """The constraint-safe control with the most progress toward ``z_d``.

    Parameters
    ----------
    x : ndarray, shape (n,)
    z_d : ndarray, shape (k,)
    theta_hat : ndarray, shape (p,)
    sweeps, converged
        Of the planning step's value iteration, passed into the PlanInfo.
    reference : ndarray, shape (k,), optional
        ID-VMC-VI's reference state, recorded in the PlanInfo.

    Returns
    -------
    u : ndarray, shape (m,)
    info : PlanInfo
        ``feasible = False``; ``target`` is the nominal next planning point, toward which the
        ID law gives ``u`` (used by the adaptation rule); ``extra["fallback"]`` says which kind
        of control was chosen and ``extra["progress"]`` its progress.

    Raises
    ------
    NoSafeControlError
        Every admissible control's nominal step crosses a constraint.
    """
    system, cons = problem.system, problem.constraints
    x = np.asarray(x, dtype=float)
    z_d = np.asarray(z_d, dtype=float)
    u, labels = candidate_controls(problem, x, z_d, theta_hat)
    xs = np.repeat(x[None], len(u), axis=0)
    with np.errstate(over="ignore", invalid="ignore"):
        x_next = system.step(xs, u, theta_hat)
    ok = np.all(np.isfinite(x_next), axis=-1) & np.all(np.isfinite(u), axis=-1)
    crossed: list[str] = []
    if cons:
        for c in cons.items:
            ends = np.where(ok[:, None], x_next, xs)
            start_depth = c.depth(x[None])[0]
            if start_depth > 0.0:
                # already violating (the true plant left the set): a step must reduce the violation
                bad = ok & (c.depth(ends) >= start_depth)
            else:
                bad = ok & c.segment_violated(xs, ends)
            if bad.any():
                crossed.append(c.name)
            ok &= ~bad
    if not ok.any():
        raise NoSafeControlError(crossed or ["a finite next state"])
    dims = cost_tracked_dims(problem.cost, len(z_d))
    progress = distance_to_go(problem, system.project(x)[None], z_d, dims)[0] - distance_to_go(
        problem, system.project(x_next[ok]), z_d, dims
    )
    pick = int(np.flatnonzero(ok)[int(np.argmax(progress))])
    info = PlanInfo(
        sweeps, converged, 1, system.project(x_next[pick]).copy(), feasible=False,
        reference=None if reference is None else np.asarray(reference, float).copy(),
        extra={"fallback": labels[pick], "progress": float(np.max(progress))},
    )  # fmt: skip
    return u[pick].copy(), info
