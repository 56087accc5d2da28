"""Compiled kernels (numba) for the hot loops; the numpy code in each solver is the reference.

Only small, self-contained loops live here. Every kernel has a numpy twin that
the tests compare it against. Besides the rows' own arrays the kernels take the named
structures of :mod:`vmcdp_cli.planning.kernels.kernel_args`: ``acts`` (``ActionSet``), ``grid``
(``ValueGrid``, the grid V lives on) and ``bell`` (``Bellman``: target, reach_tol, penalty, dt).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _interp(value, y, lower, spacing, nodes, strides, penalty, base, frac):
    """Multilinear interpolation of a flat table at one point; ``penalty`` outside the box.

    ``base`` (int64) and ``frac`` (float) are caller-owned scratch arrays of length d.
    """
    d = y.shape[0]
    for k in range(d):
        pos = (y[k] - lower[k]) / spacing[k]
        if pos < -1e-9 or pos > nodes[k] - 1 + 1e-9:
            return penalty
        b = int(np.floor(pos))
        if b < 0:
            b = 0
        if b > nodes[k] - 2:
            b = nodes[k] - 2
        f = pos - b
        if f < 0.0:
            f = 0.0
        if f > 1.0:
            f = 1.0
        base[k] = b
        frac[k] = f
    out = 0.0
    for c in range(1 << d):
        w = 1.0
        idx = 0
        for k in range(d):
            bit = (c >> (d - 1 - k)) & 1
            w *= frac[k] if bit == 1 else 1.0 - frac[k]
            idx += (base[k] + bit) * strides[k]
        if w != 0.0:
            out += w * value[idx]
    return out


@njit(cache=True, inline="always")
def _interp3(value, y0, y1, y2, lower, spacing, nodes, strides, penalty):
    """Trilinear special case of :func:`_interp` (same result, unrolled)."""
    p0 = (y0 - lower[0]) / spacing[0]
    p1 = (y1 - lower[1]) / spacing[1]
    p2 = (y2 - lower[2]) / spacing[2]
    if p0 < -1e-9 or p0 > nodes[0] - 1 + 1e-9 or p1 < -1e-9 or p1 > nodes[1] - 1 + 1e-9:
        return penalty
    if p2 < -1e-9 or p2 > nodes[2] - 1 + 1e-9:
        return penalty
    b0 = min(max(int(np.floor(p0)), 0), nodes[0] - 2)
    b1 = min(max(int(np.floor(p1)), 0), nodes[1] - 2)
    b2 = min(max(int(np.floor(p2)), 0), nodes[2] - 2)
    f0 = min(max(p0 - b0, 0.0), 1.0)
    f1 = min(max(p1 - b1, 0.0), 1.0)
    f2 = min(max(p2 - b2, 0.0), 1.0)
    s0, s1, s2 = strides[0], strides[1], strides[2]
    i = b0 * s0 + b1 * s1 + b2 * s2
    c00 = value[i] * (1.0 - f2) + value[i + s2] * f2
    c01 = value[i + s1] * (1.0 - f2) + value[i + s1 + s2] * f2
    c10 = value[i + s0] * (1.0 - f2) + value[i + s0 + s2] * f2
    c11 = value[i + s0 + s1] * (1.0 - f2) + value[i + s0 + s1 + s2] * f2
    return (c00 * (1.0 - f1) + c01 * f1) * (1.0 - f0) + (c10 * (1.0 - f1) + c11 * f1) * f0


@njit(cache=True, parallel=True)
def vi_min_over_actions(value, drift, g, state_cost, acts, grid, bell):
    """``min_a { dt (s_i + c_a) + V(F_i + G_i u_a) }`` and its argmin for every row i.

    Parameters
    ----------
    value : (K,) table over the grid
    drift : (C, n) F at the rows; g : (C, n, m) G at the rows; state_cost : (C,)
    acts : ActionSet, ``actions`` (A, m) and ``control_cost`` (A,)
    grid : ValueGrid, ``lower``, ``spacing`` (n,) float, ``counts``, ``strides`` (n,) int64
    bell : Bellman, ``z_d`` (n,) the target (next states within ``reach_tol`` of it have V = 0),
        ``penalty`` (V off the grid) and ``dt``

    Returns
    -------
    best : (C,) float; best_action : (C,) int64
    """
    actions, control_cost = acts.actions, acts.control_cost
    lower, spacing, nodes, strides = grid.lower, grid.spacing, grid.counts, grid.strides
    z_d, reach_tol, penalty, dt = bell.z_d, bell.reach_tol, bell.penalty, bell.dt
    rows, n = drift.shape
    n_act, m = actions.shape
    best = np.empty(rows)
    best_action = np.zeros(rows, np.int64)
    tol2 = reach_tol * reach_tol
    for i in prange(rows):
        y = np.empty(n)
        base = np.empty(n, np.int64)
        frac = np.empty(n)
        top = np.inf
        arg = 0
        for a in range(n_act):
            dist2 = 0.0
            for r in range(n):
                acc = drift[i, r]
                for c in range(m):
                    acc += g[i, r, c] * actions[a, c]
                y[r] = acc
                diff = acc - z_d[r]
                dist2 += diff * diff
            if dist2 <= tol2:
                future = 0.0
            else:
                future = _interp(value, y, lower, spacing, nodes, strides, penalty, base, frac)
            total = dt * (state_cost[i] + control_cost[a]) + future
            if total < top:
                top = total
                arg = a
        best[i] = top
        best_action[i] = arg
    return best, best_action


@njit(cache=True, parallel=True)
def vi_min_over_actions_const_g(value, drift, displacement, state_cost, control_cost, grid, bell):
    """:func:`vi_min_over_actions` for a state-independent G, with ``displacement[a] = G u_a`` (A, n) precomputed.

    ``control_cost`` (A,) is in the order of ``displacement``, increasing; ``grid`` and ``bell`` as in
    :func:`vi_min_over_actions`. Actions are visited in that order, and the scan stops once
    ``dt (s_i + c_a)`` alone (V >= 0) can no longer beat the best total: an admissible bound,
    so the minimum is exactly that of the full scan.
    """
    lower, spacing, nodes, strides = grid.lower, grid.spacing, grid.counts, grid.strides
    z_d, reach_tol, penalty, dt = bell.z_d, bell.reach_tol, bell.penalty, bell.dt
    rows, n = drift.shape
    n_act = displacement.shape[0]
    best = np.empty(rows)
    best_action = np.zeros(rows, np.int64)
    tol2 = reach_tol * reach_tol
    for i in prange(rows):
        y = np.empty(n)
        base = np.empty(n, np.int64)
        frac = np.empty(n)
        top = np.inf
        arg = 0
        for a in range(n_act):
            bound = dt * (state_cost[i] + control_cost[a])
            if bound >= top:
                break
            if n == 3:
                y0 = drift[i, 0] + displacement[a, 0]
                y1 = drift[i, 1] + displacement[a, 1]
                y2 = drift[i, 2] + displacement[a, 2]
                dist2 = (y0 - z_d[0]) ** 2 + (y1 - z_d[1]) ** 2 + (y2 - z_d[2]) ** 2
                if dist2 <= tol2:
                    future = 0.0
                else:
                    future = _interp3(value, y0, y1, y2, lower, spacing, nodes, strides, penalty)
            else:
                dist2 = 0.0
                for r in range(n):
                    y[r] = drift[i, r] + displacement[a, r]
                    diff = y[r] - z_d[r]
                    dist2 += diff * diff
                if dist2 <= tol2:
                    future = 0.0
                else:
                    future = _interp(value, y, lower, spacing, nodes, strides, penalty, base, frac)
            total = bound + future
            if total < top:
                top = total
                arg = a
        best[i] = top
        best_action[i] = arg
    return best, best_action
