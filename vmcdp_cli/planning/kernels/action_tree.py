"""The action lattice of VI cut into a tree of axis-aligned blocks, for the branch and bound of eq. 4.

:func:`build_action_tree` halves every control axis until a block holds at most
:data:`LEAF_ACTIONS` actions; each block keeps its index range, its control box and the smallest
control cost ``l_u`` over its actions (a lower bound of the block's stage cost, for any control
cost). :func:`shared_displacements` precomputes, for a system whose input matrix ``G`` is the same
at every state, ``G u`` per action and the box ``G [u_lo, u_hi]`` per block. The search over the
tree is :mod:`.vi_branch_bound`.
"""

from __future__ import annotations

from itertools import product
from typing import NamedTuple

import numpy as np

from vmcdp_cli.planning.kernels.kernel_args import SharedG

#: Actions per leaf block: a block with at most this many actions is evaluated exactly.
LEAF_ACTIONS = 27


class ActionTree(NamedTuple):
    """Axis-aligned blocks of the action lattice, parents before children (breadth first).

    A named tuple, so that the branch-and-bound kernel takes it as one argument.

    Attributes
    ----------
    lo, hi : ndarray of int64, shape (B, m)
        Inclusive lattice index range of each block per control axis.
    u_center, u_half : ndarray, shape (B, m)
        Centre and half-width of the block's control box.
    cost_min : ndarray, shape (B,)
        Smallest control cost ``l_u`` over the block's actions.
    child_start, child_count : ndarray of int64, shape (B,)
        The block's children are ``child_start .. child_start + child_count - 1``; 0 for a leaf.
    action_strides : ndarray of int64, shape (m,)
        Flat-index stride of each control axis (C order, as ``Grid.points``).
    """

    lo: np.ndarray
    hi: np.ndarray
    u_center: np.ndarray
    u_half: np.ndarray
    cost_min: np.ndarray
    child_start: np.ndarray
    child_count: np.ndarray
    action_strides: np.ndarray

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.lo, self.hi, self.u_center, self.u_half, self.cost_min,
                                      self.child_start, self.child_count, self.action_strides))  # fmt: skip


def build_action_tree(axes: tuple[np.ndarray, ...], control_cost: np.ndarray, leaf_actions: int = LEAF_ACTIONS):
    """Split the action lattice by halving every axis until a block holds ``<= leaf_actions`` actions.

    Parameters
    ----------
    axes : tuple of ndarray, each shape (D_c,)
        Control values per axis (``Grid.axes`` of the action grid).
    control_cost : ndarray, shape (prod D_c,)
        ``l_u`` of every action in flat (C) order.
    leaf_actions : int

    Returns
    -------
    ActionTree
    """
    counts = tuple(len(a) for a in axes)
    m = len(counts)
    cost = np.asarray(control_cost, dtype=float).reshape(counts)
    lo_list, hi_list, child_start, child_count = [], [], [], []
    lo_list.append(tuple(0 for _ in counts))
    hi_list.append(tuple(c - 1 for c in counts))
    k = 0
    while k < len(lo_list):
        lo, hi = lo_list[k], hi_list[k]
        extent = [h - lo_c + 1 for lo_c, h in zip(lo, hi)]
        if int(np.prod(extent)) <= leaf_actions:
            child_start.append(0)
            child_count.append(0)
        else:
            halves = []
            for lo_c, h, e in zip(lo, hi, extent):
                if e == 1:
                    halves.append(((lo_c, h),))
                else:
                    mid = lo_c + (e + 1) // 2 - 1
                    halves.append(((lo_c, mid), (mid + 1, h)))
            child_start.append(len(lo_list))
            kids = list(product(*halves))
            child_count.append(len(kids))
            for kid in kids:
                lo_list.append(tuple(p[0] for p in kid))
                hi_list.append(tuple(p[1] for p in kid))
        k += 1
    lo_arr = np.array(lo_list, dtype=np.int64).reshape(-1, m)
    hi_arr = np.array(hi_list, dtype=np.int64).reshape(-1, m)
    u_lo = np.stack([axes[c][lo_arr[:, c]] for c in range(m)], axis=1)
    u_hi = np.stack([axes[c][hi_arr[:, c]] for c in range(m)], axis=1)
    start = np.array(child_start, dtype=np.int64)
    count = np.array(child_count, dtype=np.int64)
    cost_min = np.empty(len(lo_arr))
    for b in range(len(lo_arr) - 1, -1, -1):  # children come after parents
        if count[b] == 0:
            cost_min[b] = cost[tuple(slice(lo_arr[b, c], hi_arr[b, c] + 1) for c in range(m))].min()
        else:
            cost_min[b] = cost_min[start[b] : start[b] + count[b]].min()
    strides = np.ones(m, dtype=np.int64)
    for c in range(m - 2, -1, -1):
        strides[c] = strides[c + 1] * counts[c + 1]
    return ActionTree(lo_arr, hi_arr, 0.5 * (u_lo + u_hi), 0.5 * (u_hi - u_lo), cost_min, start, count, strides)


def shared_displacements(tree: ActionTree, actions: np.ndarray, g: np.ndarray, drift: np.ndarray):
    """``G u_a`` per action and the box ``G [u_lo, u_hi]`` per block, for a G shared by all states.

    Parameters
    ----------
    tree : ActionTree
    actions : ndarray, shape (A, m)
    g : ndarray, shape (n, m)
    drift : ndarray, shape (C, n)
        F at the rows the boxes will be used with (sizes the round-off margin).

    Returns
    -------
    SharedG
        ``displacement`` (A, n) and ``block_centre``, ``block_half`` (B, n); the half-widths include a
        margin that covers the round-off of ``F + G u`` pointwise.
    """
    displacement = np.ascontiguousarray(actions @ g.T)
    centre = np.ascontiguousarray(tree.u_center @ g.T)
    half = tree.u_half @ np.abs(g).T
    scale = np.abs(drift).max(axis=0, initial=0.0) + np.abs(centre).max(axis=0) + half.max(axis=0)
    half = np.ascontiguousarray(half + 1e-12 * scale + 1e-300)
    return SharedG(displacement, centre, half)
