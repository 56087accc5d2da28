"""State constraints: circular obstacles and state boxes, checked at points and along segments.

The lookahead (eq. 9, 16) checks the straight segment between consecutive
samples, not just the samples; value iteration penalises nodes that violate a
constraint (Section 2: ``V(x) = Penalty`` for ``x`` outside ``S^n``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CircleObstacle:
    """Open disc ``|x[dims] - center| < radius`` that the state must stay out of."""

    center: tuple[float, float]
    radius: float
    dims: tuple[int, int] = (0, 1)
    name: str = "obstacle"

    def clearance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance to the disc boundary (negative inside), shape (N,)."""
        p = np.atleast_2d(x)[:, list(self.dims)]
        return np.hypot(*(p - np.asarray(self.center)).T) - self.radius

    def violated(self, x: np.ndarray) -> np.ndarray:
        return self.clearance(x) < 0.0

    def depth(self, x: np.ndarray) -> np.ndarray:
        """How far inside the disc each point is (0 outside), shape (N,)."""
        return np.maximum(-self.clearance(x), 0.0)

    def segment_clearance(self, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        """Smallest clearance along the segments from rows of ``xa`` to rows of ``xb``."""
        a = np.atleast_2d(xa)[:, list(self.dims)]
        b = np.atleast_2d(xb)[:, list(self.dims)]
        c = np.asarray(self.center, dtype=float)
        ab = b - a
        denom = np.einsum("ki,ki->k", ab, ab)
        t = np.where(denom > 0, np.einsum("ki,ki->k", c - a, ab) / np.where(denom > 0, denom, 1.0), 0.0)
        closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
        return np.hypot(*(closest - c).T) - self.radius

    def segment_violated(self, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        return self.segment_clearance(xa, xb) < 0.0


@dataclass(frozen=True)
class StateBox:
    """Box ``lower <= x[dims] <= upper``; a box is convex, so a segment is inside iff its ends are."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    dims: tuple[int, ...]
    name: str = "state_bounds"

    def violated(self, x: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(x)[:, list(self.dims)]
        return np.any((p < np.asarray(self.lower)) | (p > np.asarray(self.upper)), axis=-1)

    def depth(self, x: np.ndarray) -> np.ndarray:
        """Largest excursion of ``x[dims]`` beyond the box (0 inside), shape (N,)."""
        p = np.atleast_2d(x)[:, list(self.dims)]
        below = np.asarray(self.lower) - p
        above = p - np.asarray(self.upper)
        return np.maximum(np.max(np.maximum(below, above), axis=-1), 0.0)

    def segment_violated(self, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        return self.violated(xa) | self.violated(xb)


@dataclass(frozen=True)
class ConstraintSet:
    """All state constraints of a problem."""

    items: tuple = ()

    def violated(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        out = np.zeros(x.shape[0], dtype=bool)
        for c in self.items:
            out |= c.violated(x)
        return out

    def segment_violated(self, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        xa = np.atleast_2d(xa)
        out = np.zeros(xa.shape[0], dtype=bool)
        for c in self.items:
            out |= c.segment_violated(xa, xb)
        return out

    @property
    def obstacles(self) -> tuple[CircleObstacle, ...]:
        return tuple(c for c in self.items if isinstance(c, CircleObstacle))

    def __bool__(self) -> bool:
        return bool(self.items)
