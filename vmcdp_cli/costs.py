"""Stage costs ``L(x, u) = T * l(x, u)``, with ``l`` the running cost per unit time.

Every cost here is separable, ``l = l_x(x, z_d) + l_u(u)``: the VI kernel adds a
state column and a control row instead of evaluating a state x action table.

* :class:`QuadraticTrackingCost`: ``l = (z_d - z)^T Q (z_d - z) + u^T R u`` (paper eq. 49,
  Example 1), with ``z`` the planning coordinates of ``x``.
* :class:`MinimumTimeCost`: ``l = 1`` (Example 2), so the performance index is the
  arrival time in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class QuadraticTrackingCost:
    """Quadratic tracking cost; Q is (k, k) over planning coordinates, R is (m, m)."""

    q: np.ndarray
    r: np.ndarray
    dt: float
    plan_dims: tuple[int, ...]

    def state_part(self, x: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``l_x``, shape (N,), for x of shape (N, n)."""
        e = np.asarray(z_d) - np.atleast_2d(x)[:, list(self.plan_dims)]
        return np.einsum("ki,ij,kj->k", e, self.q, e)

    def control_part(self, u: np.ndarray) -> np.ndarray:
        """``l_u``, shape (M,), for u of shape (M, m)."""
        u = np.atleast_2d(u)
        return np.einsum("ki,ij,kj->k", u, self.r, u)

    def stage(self, x: np.ndarray, u: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``L = T l`` for paired rows of x (N, n) and u (N, m), shape (N,)."""
        return self.dt * (self.state_part(x, z_d) + self.control_part(u))


@dataclass(frozen=True)
class MinimumTimeCost:
    """``l = 1``: every step costs T."""

    dt: float
    plan_dims: tuple[int, ...] = field(default=())

    def state_part(self, x, z_d):
        return np.ones(np.atleast_2d(x).shape[0])

    def control_part(self, u):
        return np.zeros(np.atleast_2d(u).shape[0])

    def stage(self, x, u, z_d):
        return self.dt * self.state_part(x, z_d)
