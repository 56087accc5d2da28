"""Immutable rectilinear grids with uniform spacing and multilinear interpolation.

A :class:`Grid` is built with the named factory :meth:`Grid.uniform`. Flat node
indices are in C order (the last axis varies fastest), which is the order of
:meth:`Grid.points` and of every value table the solvers hold.

Multilinear interpolation of a table ``values`` at a point ``z`` is the weighted
sum of the ``2**d`` corner values of the cell holding ``z``; the weights are
products of the per-axis fractions, so the interpolant is exact on functions
that are affine in each coordinate.

Periodic axes (angles, issue 19)
--------------------------------
An axis that is an angle (``angles``) and spans a full turn (``upper - lower``
within :data:`FULL_TURN_TOL` of 2 pi) is *periodic*: ``upper`` is set to
``lower + 2 pi`` exactly, its two end nodes (the seam) stand for the same angle,
and every point query first wraps the coordinate into ``[lower, lower + 2 pi)``
(so a periodic axis never counts as outside). An angle axis that spans less than
a full turn is an ordinary interval: points are not wrapped and a point outside
it is outside. :meth:`Grid.unrolled` gives the same interpolant on a table with
each periodic axis repeated over three turns, for kernels that do not wrap.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

#: Points this far outside the box (in units of one cell) still count as inside.
INSIDE_SLACK = 1e-9

#: An angle axis whose span is within this of 2 pi is a full turn (periodic).
FULL_TURN_TOL = 1e-4

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Grid:
    """A uniform grid over a box in ``d`` dimensions.

    Attributes
    ----------
    lower, upper : ndarray, shape (d,)
        Box corners; ``lower < upper`` on every axis.
    nodes : tuple of int, length d
        Nodes per axis, each ``>= 2``.
    periodic : tuple of int
        Axes that are angles spanning a full turn (see the module docstring).
    """

    lower: np.ndarray
    upper: np.ndarray
    nodes: tuple[int, ...]
    periodic: tuple[int, ...] = ()

    @classmethod
    def uniform(cls, lower, upper, nodes, angles=()) -> "Grid":
        """Build a grid from box corners and a node count (scalar or per axis).

        ``angles`` lists the axes that are angles; those spanning a full turn become periodic.
        """
        lower = np.atleast_1d(np.asarray(lower, dtype=float)).copy()
        upper = np.atleast_1d(np.asarray(upper, dtype=float)).copy()
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ValueError("lower and upper must be 1-D and of equal length")
        counts = np.broadcast_to(np.asarray(nodes, dtype=int), lower.shape)
        if np.any(counts < 2):
            raise ValueError("every axis needs at least 2 nodes")
        if np.any(upper <= lower):
            raise ValueError("upper must exceed lower on every axis")
        periodic = tuple(int(a) for a in sorted(set(angles)) if abs(upper[a] - lower[a] - TWO_PI) <= FULL_TURN_TOL)
        for a in periodic:
            upper[a] = lower[a] + TWO_PI
        lower.flags.writeable = False
        upper.flags.writeable = False
        return cls(lower, upper, tuple(int(c) for c in counts), periodic)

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
    def wrap(self, z: np.ndarray) -> np.ndarray:
        """Points with each periodic coordinate wrapped into ``[lower, lower + 2 pi)``, shape (..., d).

        The arithmetic is ``lower + mod(z - lower, 2 pi)``, as in the compiled kernels.
        """
        z = np.asarray(z, dtype=float)
        if not self.periodic:
            return z
        z = z.copy()
        for a in self.periodic:
            z[..., a] = self.lower[a] + np.mod(z[..., a] - self.lower[a], TWO_PI)
        return z

    def contains(self, z: np.ndarray) -> np.ndarray:
        """Whether each point lies in the box (with a round-off slack), shape (...,).

        A periodic coordinate is always inside.
        """
        z = self.wrap(z)
        slack = INSIDE_SLACK * self.spacing
        return np.all((z >= self.lower - slack) & (z <= self.upper + slack), axis=-1)

    def nearest_index(self, z: np.ndarray) -> np.ndarray:
        """Flat index of the node nearest to each point, shape (...,)."""
        z = self.wrap(z)
        idx = np.rint((z - self.lower) / self.spacing).astype(np.int64)
        idx = np.clip(idx, 0, np.asarray(self.nodes) - 1)
        return idx @ self.strides

    def nearest_node(self, z: np.ndarray) -> np.ndarray:
        """Coordinates of the node nearest to each point, shape (..., d).

        On a periodic axis the node is in ``[lower, upper]``: compare it with ``z`` by a wrapped difference.
        """
        z = self.wrap(z)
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
            Whether the point lies in the box (always, on a periodic axis).
        """
        z = self.wrap(z)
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

    def unrolled(self) -> tuple["Grid", np.ndarray]:
        """This grid with every periodic axis repeated over three turns, and where its nodes come from.

        Periodic axis ``a`` with ``N`` nodes becomes ``[lower - 2 pi, upper + 2 pi]`` with
        ``3 (N - 1) + 1`` nodes at the same spacing; the middle turn is this grid, and the others
        repeat it (the seam node ``upper`` is node ``lower`` one turn on). Interpolating
        ``values[source]`` on the unrolled grid at a point within one turn of this grid's range gives
        this grid's periodic interpolant there without wrapping (up to round-off), and a range of
        nodes of the unrolled grid that crosses the seam holds exactly the node values of both
        pieces, so range minima over it are exact (used by VI's compiled kernels).

        Returns
        -------
        grid : Grid
            The unrolled grid (no periodic axes).
        source : ndarray of int64, shape (grid.size,)
            Flat index, in this grid, of each node of the unrolled grid.
        """
        lower, upper, counts, maps = self.lower.copy(), self.upper.copy(), list(self.nodes), []
        for a, count in enumerate(self.nodes):
            if a in self.periodic:
                turn = count - 1
                lower[a] -= TWO_PI
                upper[a] += TWO_PI
                counts[a] = 3 * turn + 1
                j = np.arange(counts[a]) - turn
                maps.append(np.where((j >= 0) & (j <= turn), j, np.mod(j, turn)))
            else:
                maps.append(np.arange(count))
        grid = Grid.uniform(lower, upper, counts)
        mesh = np.meshgrid(*maps, indexing="ij")
        source = sum(m.ravel().astype(np.int64) * s for m, s in zip(mesh, self.strides))
        return grid, np.asarray(source, dtype=np.int64)
