"""Immutable rectilinear grids with uniform spacing and multilinear interpolation.

A :class:`Grid` is built with the named factory :meth:`Grid.uniform`. Flat node
indices are in C order (the last axis varies fastest), which is the order of
:meth:`Grid.points` and of every value table the solvers hold.

Multilinear interpolation of a table ``values`` at a point ``z`` is the weighted
sum of the ``2**d`` corner values of the cell holding ``z``; the weights are
products of the per-axis fractions, so the interpolant is exact on functions
that are affine in each coordinate.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

#: Points this far outside the box (in units of one cell) still count as inside.
INSIDE_SLACK = 1e-9


@dataclass(frozen=True)
class Grid:
    """A uniform grid over a box in ``d`` dimensions.

    Attributes
    ----------
    lower, upper : ndarray, shape (d,)
        Box corners; ``lower < upper`` on every axis.
    nodes : tuple of int, length d
        Nodes per axis, each ``>= 2``.
    """

    lower: np.ndarray
    upper: np.ndarray
    nodes: tuple[int, ...]

    @classmethod
    def uniform(cls, lower, upper, nodes) -> "Grid":
        """Build a grid from box corners and a node count (scalar or per axis)."""
        lower = np.atleast_1d(np.asarray(lower, dtype=float)).copy()
        upper = np.atleast_1d(np.asarray(upper, dtype=float)).copy()
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ValueError("lower and upper must be 1-D and of equal length")
        counts = np.broadcast_to(np.asarray(nodes, dtype=int), lower.shape)
        if np.any(counts < 2):
            raise ValueError("every axis needs at least 2 nodes")
        if np.any(upper <= lower):
            raise ValueError("upper must exceed lower on every axis")
        lower.flags.writeable = False
        upper.flags.writeable = False
        return cls(lower, upper, tuple(int(c) for c in counts))

    # ------------------------------------------------------------------ shape
    @property
    def ndim(self) -> int:
        return len(self.nodes)

    @property
    def size(self) -> int:
        return int(np.prod(self.nodes))

    @property
    def spacing(self) -> np.ndarray:
        return (self.upper - self.lower) / (np.asarray(self.nodes) - 1)

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        return tuple(np.linspace(lo, hi, k) for lo, hi, k in zip(self.lower, self.upper, self.nodes))

    @property
    def strides(self) -> np.ndarray:
        """Flat-index stride of each axis, shape (d,)."""
        s = np.ones(self.ndim, dtype=np.int64)
        for i in range(self.ndim - 2, -1, -1):
            s[i] = s[i + 1] * self.nodes[i + 1]
        return s

    def points(self) -> np.ndarray:
        """All nodes, shape (size, d), in flat-index order."""
        mesh = np.meshgrid(*self.axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=-1)

    # ---------------------------------------------------------- point queries
    def contains(self, z: np.ndarray) -> np.ndarray:
        """Whether each point lies in the box (with a round-off slack), shape (...,)."""
        z = np.asarray(z, dtype=float)
        slack = INSIDE_SLACK * self.spacing
        return np.all((z >= self.lower - slack) & (z <= self.upper + slack), axis=-1)

    def nearest_index(self, z: np.ndarray) -> np.ndarray:
        """Flat index of the node nearest to each point, shape (...,)."""
        z = np.asarray(z, dtype=float)
        idx = np.rint((z - self.lower) / self.spacing).astype(np.int64)
        idx = np.clip(idx, 0, np.asarray(self.nodes) - 1)
        return idx @ self.strides

    def nearest_node(self, z: np.ndarray) -> np.ndarray:
        """Coordinates of the node nearest to each point, shape (..., d)."""
        z = np.asarray(z, dtype=float)
        idx = np.clip(np.rint((z - self.lower) / self.spacing), 0, np.asarray(self.nodes) - 1)
        return self.lower + idx * self.spacing

    def stencil(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Corner indices and weights of multilinear interpolation.

        Parameters
        ----------
        z : ndarray, shape (..., d)

        Returns
        -------
        index : ndarray of int64, shape (..., 2**d)
            Flat indices of the cell corners (valid even for points outside).
        weight : ndarray, shape (..., 2**d)
            Non-negative weights summing to one.
        inside : ndarray of bool, shape (...,)
            Whether the point lies in the box.
        """
        z = np.asarray(z, dtype=float)
        inside = self.contains(z)
        nodes = np.asarray(self.nodes)
        pos = (z - self.lower) / self.spacing
        base = np.clip(np.floor(pos).astype(np.int64), 0, nodes - 2)
        frac = np.clip(pos - base, 0.0, 1.0)
        strides = self.strides
        corners = np.array(list(product((0, 1), repeat=self.ndim)), dtype=np.int64)  # (2**d, d)
        base_flat = base @ strides
        index = base_flat[..., None] + corners @ strides
        weight = np.ones(z.shape[:-1] + (len(corners),))
        for axis in range(self.ndim):
            f = frac[..., axis][..., None]
            weight *= np.where(corners[:, axis] == 1, f, 1.0 - f)
        return index, weight, inside

    def interpolate(self, values: np.ndarray, z: np.ndarray, outside: float = np.nan) -> np.ndarray:
        """Multilinear interpolation of a flat table at points ``z``.

        Parameters
        ----------
        values : ndarray, shape (size,)
        z : ndarray, shape (..., d)
        outside : float
            Value returned for points outside the box.

        Returns
        -------
        ndarray, shape (...,)
        """
        index, weight, inside = self.stencil(z)
        out = np.sum(values[index] * weight, axis=-1)
        return np.where(inside, out, outside)
