"""Exact range minima over a value table on a grid, from a sparse table (the future bound of eq. 4's branch and bound).

Multilinear interpolation is a convex combination of the corners of the cell holding the point, so
on a box of next states it is bounded below by the smallest node value of the cells the box
touches. :func:`build_range_min` builds, once per sweep, the sparse table whose level ``k`` holds
the minima over cubes of ``2^k`` nodes per axis (``range_min_levels(nodes) * K`` entries for a
table of ``K`` nodes); :func:`range_min` answers the minimum over any node box from at most
``2^n``-fold overlapping cubes of one level, exactly.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def range_min_levels(nodes) -> int:
    """Levels of the sparse range-minimum table over a grid with ``nodes`` per axis."""
    return int(np.floor(np.log2(min(nodes)))) + 1


@njit(cache=True)
def build_range_min(value, nodes, strides, levels):
    """Sparse table of window minima over a flat grid table.

    ``table[k, j]`` is the minimum of ``value`` over the cube of ``2^k`` nodes per axis whose
    lowest corner is node ``j`` (``+inf`` where the cube would leave the grid).

    Parameters
    ----------
    value : ndarray, shape (K,)
    nodes, strides : ndarray of int64, shape (n,)
    levels : int

    Returns
    -------
    table : ndarray, shape (levels, K)
    """
    size = value.shape[0]
    n = nodes.shape[0]
    table = np.empty((levels, size))
    table[0, :] = value
    idx = np.zeros(n, np.int64)
    for k in range(1, levels):
        half = 1 << (k - 1)
        width = 1 << k
        for j in range(size):
            rem = j
            ok = True
            for r in range(n):
                idx[r] = rem // strides[r]
                rem -= idx[r] * strides[r]
                if idx[r] + width > nodes[r]:
                    ok = False
            if not ok:
                table[k, j] = np.inf
                continue
            low = np.inf
            for c in range(1 << n):
                off = 0
                for r in range(n):
                    if (c >> r) & 1:
                        off += half * strides[r]
                v = table[k - 1, j + off]
                if v < low:
                    low = v
            table[k, j] = low
    return table


@njit(cache=True, inline="always")
def range_min(table, lo, hi, strides, count, digit):
    """Minimum of the table's level 0 over the node box ``lo..hi`` (inclusive), exact.

    ``count`` and ``digit`` are int64 scratch arrays of length n.
    """
    n = lo.shape[0]
    short = hi[0] - lo[0] + 1
    for r in range(1, n):
        e = hi[r] - lo[r] + 1
        if e < short:
            short = e
    k = 0
    while (2 << k) <= short:
        k += 1
    width = 1 << k
    low = np.inf
    if n == 3:
        n0 = (hi[0] - lo[0] + width) // width
        n1 = (hi[1] - lo[1] + width) // width
        n2 = (hi[2] - lo[2] + width) // width
        for d0 in range(n0):
            s0 = (lo[0] + d0 * width if d0 < n0 - 1 else hi[0] - width + 1) * strides[0]
            for d1 in range(n1):
                s1 = s0 + (lo[1] + d1 * width if d1 < n1 - 1 else hi[1] - width + 1) * strides[1]
                for d2 in range(n2):
                    v = table[k, s1 + (lo[2] + d2 * width if d2 < n2 - 1 else hi[2] - width + 1) * strides[2]]
                    if v < low:
                        low = v
        return low
    for r in range(n):
        count[r] = (hi[r] - lo[r] + width) // width
        digit[r] = 0
    while True:
        idx = 0
        for r in range(n):
            s = lo[r] + digit[r] * width
            if digit[r] == count[r] - 1:
                s = hi[r] - width + 1
            idx += s * strides[r]
        v = table[k, idx]
        if v < low:
            low = v
        r = n - 1
        while r >= 0:
            digit[r] += 1
            if digit[r] < count[r]:
                break
            digit[r] = 0
            r -= 1
        if r < 0:
            break
    return low
