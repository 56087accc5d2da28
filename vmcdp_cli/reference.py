"""Reference-state rules for the VMC line (eq. 11).

* ``current_state``: the planning coordinates of the state at each step (Example 1).
* ``point``: a fixed point given in the config.
* ``tangent_to_obstacle``: where a tangent line from the target to a circular
  obstacle meets an axis-parallel line ``z[line_dim] = line_value`` (Example 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def tangent_to_obstacle(
    target: np.ndarray,
    center: np.ndarray,
    radius: float,
    line_dim: int,
    line_value: float,
    side: str = "upper",
) -> np.ndarray:
    """Intersection of a tangent from ``target`` to a circle with the line ``z[line_dim] = line_value``.

    Parameters
    ----------
    target, center : ndarray, shape (2,)
    radius : float
    line_dim : int
        0 or 1: which coordinate is fixed on the line.
    line_value : float
    side : {"upper", "lower"}
        Of the two tangents, the one whose tangent point has the larger ("upper")
        or smaller ("lower") first coordinate.

    Returns
    -------
    ndarray, shape (2,)
    """
    p = np.asarray(target, dtype=float)
    c = np.asarray(center, dtype=float)
    d = float(np.linalg.norm(c - p))
    if d <= radius:
        raise ValueError("the target lies inside the obstacle: no tangent exists")
    base = np.arctan2(c[1] - p[1], c[0] - p[0])
    half = np.arcsin(radius / d)
    reach = d * np.cos(half)
    options = []
    for ang in (base + half, base - half):
        direction = np.array([np.cos(ang), np.sin(ang)])
        touch = p + reach * direction
        if abs(direction[line_dim]) < 1e-12:
            continue
        t = (line_value - p[line_dim]) / direction[line_dim]
        options.append((touch[0], p + t * direction))
    if not options:
        raise ValueError("the tangent lines are parallel to the given line")
    options.sort(key=lambda o: o[0])
    point = options[-1][1] if side == "upper" else options[0][1]
    point[line_dim] = line_value
    return point


@dataclass(frozen=True)
class ReferenceRule:
    """How the VMC reference state is chosen at each planning step."""

    kind: str  # "current_state" or "point"
    point: np.ndarray | None = None

    def reference(self, z_current: np.ndarray, z_d: np.ndarray | None = None) -> np.ndarray:
        """The reference state of the VMC line from ``z_current`` toward the command ``z_d``.

        Parameters
        ----------
        z_current : ndarray, shape (k,)
            Planning coordinates of the current state.
        z_d : ndarray, shape (k,), optional
            The command (the line's end at v = 1); rules that depend on it use it.
        """
        if self.kind == "current_state":
            return np.asarray(z_current, dtype=float)
        return np.asarray(self.point, dtype=float)
