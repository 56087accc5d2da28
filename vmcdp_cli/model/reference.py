"""Reference-state rules for the VMC line (eq. 11).

* ``current_state``: the planning coordinates of the state at each step (Example 1).
* ``point``: a fixed point given in the config.
* ``tangent_to_obstacle``: where a tangent line from the target to a circular
  obstacle meets an axis-parallel line ``z[line_dim] = line_value`` (Example 2).

Keeping the line clear (an extension of the paper's rules): when the segment
from the rule's reference to the command crosses an obstacle, the reference is
re-chosen on a tangent line from the command to the blocking obstacle (the
tangent construction of Example 2), at the foot of the perpendicular from the
rule's reference, so that every point of the new VMC line lies outside the
obstacles. See :func:`clear_reference` and ``docs/method.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vmcdp_cli.model.constraints import CircleObstacle
from vmcdp_cli.model.systems.base import wrap_angle

#: A segment whose clearance is above ``-BLOCK_TOL * max(1, radius)`` does not cross (grazing lines stay clear).
BLOCK_TOL = 1e-9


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


def _segment_closest(a: list[float], b: list[float], obstacle: CircleObstacle) -> tuple[float, float]:
    """``(clearance, s)`` of the segment ``a -> b`` to a circle, ``s`` in [0, 1] the closest position.

    Plain float arithmetic: this runs at every ID-VMC-VI step and must cost microseconds.
    """
    i, j = obstacle.dims
    ax, ay, bx, by = a[i], a[j], b[i], b[j]
    cx, cy = obstacle.center
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    s = min(max(((cx - ax) * dx + (cy - ay) * dy) / den, 0.0), 1.0) if den > 0.0 else 0.0
    return math.hypot(ax + s * dx - cx, ay + s * dy - cy) - obstacle.radius, s


def blocking_obstacles(
    start: np.ndarray, end: np.ndarray, obstacles: tuple[CircleObstacle, ...]
) -> list[tuple[float, CircleObstacle]]:
    """The obstacles that the segment ``start -> end`` crosses, ordered from ``start``.

    Parameters
    ----------
    start, end : ndarray, shape (k,)
        Planning points; each obstacle's ``dims`` index the planning coordinates.
    obstacles : tuple of CircleObstacle

    Returns
    -------
    list of (float, CircleObstacle)
        ``(s, obstacle)`` with ``s`` in [0, 1] the position along the segment closest to the centre.
    """
    out = []
    a = np.asarray(start, dtype=float).tolist()
    b = np.asarray(end, dtype=float).tolist()
    for ob in obstacles:
        clearance, s = _segment_closest(a, b, ob)
        if clearance < -BLOCK_TOL * max(1.0, ob.radius):
            out.append((s, ob))
    out.sort(key=lambda item: item[0])
    return out


def tangent_feet(base: np.ndarray, z_d: np.ndarray, obstacle: CircleObstacle, margin: float) -> list[np.ndarray]:
    """Feet of the perpendiculars from ``base`` on the two tangent lines from ``z_d`` to an obstacle.

    The obstacle is inflated to radius ``r (1 + margin)``; only the obstacle's two planning
    coordinates of ``base`` change. A foot behind the command (on the far side of ``z_d``) is
    left out, and none exists when the command lies within the inflated disc.

    Parameters
    ----------
    base, z_d : ndarray, shape (k,)
    obstacle : CircleObstacle
        Its ``dims`` index the planning coordinates.
    margin : float
        Relative inflation of the radius.

    Returns
    -------
    list of ndarray, shape (k,)
        Zero, one or two reference points.
    """
    dims = list(obstacle.dims)
    p = np.asarray(z_d, dtype=float)[dims]
    c = np.asarray(obstacle.center, dtype=float)
    radius = obstacle.radius * (1.0 + margin)
    dist = float(np.linalg.norm(c - p))
    if dist <= radius:
        return []
    base_angle = np.arctan2(c[1] - p[1], c[0] - p[0])
    half = np.arcsin(radius / dist)
    feet = []
    q = np.asarray(base, dtype=float)
    for ang in (base_angle + half, base_angle - half):
        direction = np.array([np.cos(ang), np.sin(ang)])
        t = float((q[dims] - p) @ direction)
        if t <= 0.0:
            continue
        ref = q.copy()
        ref[dims] = p + t * direction
        feet.append(ref)
    return feet


def clear_reference(
    base: np.ndarray, z_d: np.ndarray, obstacles: tuple[CircleObstacle, ...], margin: float
) -> np.ndarray:
    """A reference whose VMC line to ``z_d`` crosses no obstacle, or ``base`` if its line is clear.

    When the segment ``base -> z_d`` crosses obstacles, the candidates are the feet of the
    perpendiculars from ``base`` on the tangent lines from ``z_d`` to each blocking obstacle
    (:func:`tangent_feet`). The clear candidate with the shortest detour
    ``|base - ref| + |ref - z_d|`` wins, preferring one reachable from ``base`` in a straight
    line. If none is clear, the obstacles blocking the best candidate's line join the set and
    the search repeats (one obstacle after another); when no obstacle is left to add, the best
    blocked candidate is returned, and the planner's lookahead and constraint-safe fallback
    keep the executed steps clear.

    Parameters
    ----------
    base, z_d : ndarray, shape (k,)
    obstacles : tuple of CircleObstacle
        In planning coordinates.
    margin : float
        Relative inflation of each radius for the tangent lines.

    Returns
    -------
    ndarray, shape (k,)
    """
    base = np.asarray(base, dtype=float)
    blocking = [ob for _, ob in blocking_obstacles(base, z_d, obstacles)]
    if not blocking:
        return base
    considered: list[CircleObstacle] = []
    best = base
    for _ in range(len(obstacles)):
        for ob in blocking:
            if ob not in considered:
                considered.append(ob)
        options = [ref for ob in considered for ref in tangent_feet(base, z_d, ob, margin)]
        if not options:
            return base

        options = _ranked(options, base, z_d, obstacles)
        clear = [ref for ref in options if not blocking_obstacles(ref, z_d, obstacles)]
        if clear:
            return clear[0]
        best = options[0]
        blocking = [ob for _, ob in blocking_obstacles(best, z_d, obstacles) if ob not in considered]
        if not blocking:
            break
    return best


def _ranked(
    options: list[np.ndarray], base: np.ndarray, z_d: np.ndarray, obstacles: tuple[CircleObstacle, ...]
) -> list[np.ndarray]:
    """Options reachable from ``base`` in a straight line first, then by detour ``|base - ref| + |ref - z_d|``.

    Detours equal to within a relative 1e-9 keep their given order (the counter-clockwise tangent
    first), so that a reference on the symmetry line of an obstacle does not flip sides from one
    step to the next on round-off.
    """
    def detour(ref: np.ndarray) -> float:
        return float(np.linalg.norm(ref - base) + np.linalg.norm(np.asarray(z_d) - ref))

    straight = [r for r in options if not blocking_obstacles(base, r, obstacles)]
    crossing = [r for r in options if blocking_obstacles(base, r, obstacles)]
    out = []
    for group in (straight, crossing):
        while group:
            shortest = min(detour(r) for r in group)
            pick = next(r for r in group if detour(r) <= shortest * (1.0 + 1e-9) + 1e-12)
            out.append(pick)
            group = [r for r in group if r is not pick]
    return out


@dataclass(frozen=True)
class ReferenceRule:
    """How the VMC reference state is chosen at each planning step.

    Attributes
    ----------
    kind : {"current_state", "point"}
    point : ndarray, shape (k,), optional
        The fixed reference of rule ``point``.
    obstacles : tuple of CircleObstacle
        The circular obstacles in planning coordinates (``dims`` index the planning point).
    keep_clear : bool
        Re-choose the reference when its line to the command crosses an obstacle.
    margin : float
        Relative inflation of the radii for the tangent lines of :func:`clear_reference`.
    angles : tuple of int
        Planning coordinates that are angles: the VMC line starts at the reference with these
        wrapped to (-pi, pi] (the state itself may have turned past pi).
    """

    kind: str  # "current_state" or "point"
    point: np.ndarray | None = None
    obstacles: tuple[CircleObstacle, ...] = ()
    keep_clear: bool = True
    margin: float = 0.01
    angles: tuple[int, ...] = ()
    _memo: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    def base_reference(self, z_current: np.ndarray) -> np.ndarray:
        """The rule's own reference, before the line is kept clear, shape (k,)."""
        if self.kind == "current_state":
            base = np.asarray(z_current, dtype=float)
        else:
            base = np.asarray(self.point, dtype=float)
        if self.angles:
            base = base.copy()
            base[list(self.angles)] = wrap_angle(base[list(self.angles)])
        return base

    def reference(self, z_current: np.ndarray, z_d: np.ndarray | None = None) -> np.ndarray:
        """The reference state of the VMC line from ``z_current`` toward the command ``z_d``.

        Parameters
        ----------
        z_current : ndarray, shape (k,)
            Planning coordinates of the current state.
        z_d : ndarray, shape (k,), optional
            The command (the line's end at v = 1); rules that depend on it use it.

        Returns
        -------
        ndarray, shape (k,)
            The rule's reference, or, when its line to ``z_d`` crosses an obstacle and
            ``keep_clear`` is set, the one :func:`clear_reference` chooses.
        """
        base = self.base_reference(z_current)
        if z_d is None or not self.keep_clear or not self.obstacles:
            return base
        if self.kind != "point":
            return clear_reference(base, np.asarray(z_d, dtype=float), self.obstacles, self.margin)
        key = tuple(np.asarray(z_d, dtype=float).tolist())  # a fixed point: one answer per command
        if key not in self._memo:
            self._memo[key] = clear_reference(base, np.asarray(z_d, dtype=float), self.obstacles, self.margin)
        return self._memo[key]

    def line_warning(self, z_current: np.ndarray, z_d: np.ndarray) -> str | None:
        """A sentence for ``validate`` when the rule's line from ``z_current`` to ``z_d`` crosses an obstacle."""
        base = self.base_reference(z_current)
        blocked = blocking_obstacles(base, np.asarray(z_d, dtype=float), self.obstacles)
        if not blocked:
            return None
        names = ", ".join(ob.name for _, ob in blocked)
        line = f"the initial VMC line from {np.round(base, 4).tolist()} to {np.round(z_d, 4).tolist()} crosses {names}"
        if not self.keep_clear:
            return (
                f"{line}; with reference.keep_clear false, ID-VMC-VI's candidates on it that lie behind the "
                "obstacle are infeasible, and steps with no feasible candidate use the constraint-safe fallback"
            )
        ref = self.reference(z_current, z_d)
        still = blocking_obstacles(ref, np.asarray(z_d, dtype=float), self.obstacles)
        if still:
            return (
                f"{line}; no tangent line from the command clears every obstacle, so ID-VMC-VI keeps the "
                f"reference {np.round(ref, 4).tolist()} (still crossing {', '.join(ob.name for _, ob in still)}) "
                "and relies on its lookahead and the constraint-safe fallback; consider command.waypoints"
            )
        return (
            f"{line}; ID-VMC-VI will re-choose the reference on a tangent from the command, starting at "
            f"{np.round(ref, 4).tolist()} (reference.keep_clear)"
        )
