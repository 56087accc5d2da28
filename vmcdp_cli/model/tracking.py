"""Which planning coordinates a run tracks, and the tracking error over them.

The error columns, ``final_error`` and the arrival test of the closed loop use
only the *tracked* components of the command: those the stage cost penalises
(a quadratic cost's nonzero diagonal of Q, the ``<name>_d`` an expression cost
uses), or the ones listed in ``simulation.error_dims``. A cost that tracks
nothing (minimum time, or an expression without ``<name>_d``) tracks every
planning coordinate: arrival then means reaching the whole command. Angle
components are wrapped to (-pi, pi].
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.costs import Cost
from vmcdp_cli.model.systems.base import ControlAffineSystem, wrap_angle


def cost_tracked_dims(cost: Cost, k: int) -> tuple[int, ...]:
    """Indices (into the k planning coordinates) of the command components ``cost`` penalises.

    Parameters
    ----------
    cost : Cost
        Its :meth:`~vmcdp_cli.model.costs.Cost.tracked_plan_dims`: a quadratic cost's nonzero
        diagonal of Q, the command symbols an expression cost's state part uses.
    k : int
        Number of planning coordinates.

    Returns
    -------
    tuple of int
        Every coordinate when the cost tracks none.
    """
    dims = tuple(int(d) for d in cost.tracked_plan_dims())
    return dims if dims else tuple(range(k))


def plan_angles(system: ControlAffineSystem) -> tuple[int, ...]:
    """Indices (into the planning coordinates) of the planning coordinates that are angles."""
    return tuple(i for i, d in enumerate(system.plan_dims) if d in system.angle_dims)


def plan_difference(system: ControlAffineSystem, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` of planning points, angle components wrapped to (-pi, pi], shape (..., k)."""
    diff = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    angles = list(plan_angles(system))
    if angles:
        diff = diff.copy()
        diff[..., angles] = wrap_angle(diff[..., angles])
    return diff


def plan_distance(system: ControlAffineSystem, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean norm of :func:`plan_difference` over all planning coordinates, shape (...,)."""
    return np.linalg.norm(plan_difference(system, a, b), axis=-1)


def tracking_error(system: ControlAffineSystem, z: np.ndarray, z_d: np.ndarray, dims: tuple[int, ...]) -> np.ndarray:
    """Euclidean distance from planning point(s) ``z`` to the command over the tracked components.

    Parameters
    ----------
    z : ndarray, shape (..., k)
    z_d : ndarray, shape (k,)
    dims : tuple of int
        Tracked planning coordinates.

    Returns
    -------
    ndarray, shape (...)
    """
    diff = np.asarray(z, dtype=float) - np.asarray(z_d, dtype=float)
    plan = list(system.plan_dims)
    angles = [i for i, d in enumerate(plan) if d in system.angle_dims]
    if angles:
        diff = diff.copy()
        diff[..., angles] = wrap_angle(diff[..., angles])
    tracked = diff[..., list(dims)]
    if tracked.ndim == 1:
        return np.linalg.norm(tracked)  # numpy's 1-D norm, bit for bit what a single point always got
    return np.linalg.norm(tracked, axis=-1)
