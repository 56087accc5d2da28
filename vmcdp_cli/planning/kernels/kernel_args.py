"""The compiled kernels' arguments, grouped into named structures and built in one place.

numba (nopython) takes a :func:`collections.namedtuple`-like instance of arrays and scalars as one
argument and reads its fields by name, so a kernel entry point takes a handful of structures that say
what they are instead of 20-32 positional values:

* :class:`KernelSystem`: the system's data (``make_aux`` constants, planning coordinates, sizes) and
  the time step ``dt``, read from the system, its one owner, whenever the structure is built;
* :class:`StageCost`: the stage cost's weights;
* :class:`Constraints`: the circle obstacles and the state-box rows;
* :class:`StateGrid`: ID-VI's state grid and its nodes;
* :class:`Evaluation`: the value-evaluation settings; :class:`Lookahead`: the lookahead's;
* :class:`PcpLine`: ID-VMC-VI's line of PCP nodes;
* for the VI kernels (:mod:`.vi_exhaustive`, :mod:`.vi_branch_bound`): :class:`ValueGrid` (the grid V
  is interpolated on), :class:`Bellman` (target, reach_tol, penalty and ``dt`` of eq. 4),
  :class:`ActionSet` and :class:`SharedG`, with :class:`Constraints` and the
  :class:`~vmcdp_cli.planning.kernels.action_tree.ActionTree`.

Each type is defined here once, and both the generated kernel modules (the template imports this
module) and the VI kernels use these classes, so a structure's numba type, and with it the key of
numba's cache, is the same in every module and every process. The builders give every field a fixed
dtype (float64 or int64 arrays, Python floats, ints and bools), so one specialisation serves every call.

Inside a kernel a structure's fields belong to the caller like the structure itself, so a kernel may
take :func:`~vmcdp_cli.planning.kernels.borrowed.borrowed` views of them (the rule of that module);
the template's ``_..._into`` functions rebuild the constraints as a ``Constraints`` of borrowed views
for the checks of their hot loops.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vmcdp_cli.model.constraints import CircleObstacle, StateBox


class KernelSystem(NamedTuple):
    """The system as the generated kernels see it.

    Attributes
    ----------
    consts : ndarray, shape (c,)
        The constants of the system's ``make_aux(theta, consts)`` (its ``KernelSpec.consts``).
    plan_dims : ndarray of int64, shape (k,)
        State index of each planning coordinate.
    dt : float
        The time step T (``system.dt``; no other copy reaches the kernels).
    n, m : int
        State and control dimensions.
    """

    consts: np.ndarray
    plan_dims: np.ndarray
    dt: float
    n: int
    m: int


class StageCost(NamedTuple):
    """The weights the module's ``stage(x, u, z_d, q, r, dt)`` takes.

    Attributes
    ----------
    q, r : ndarray, shape (k, k) and (m, m)
        A quadratic cost's weights; zeros for any other cost (its stage function ignores them).
    """

    q: np.ndarray
    r: np.ndarray


class Constraints(NamedTuple):
    """State constraints as data: circles and state-box rows (all empty without constraints).

    Attributes
    ----------
    centers : ndarray, shape (C, 2)
    radii : ndarray, shape (C,)
    cdims : ndarray of int64, shape (C, 2)
        The two state coordinates each circle lives in.
    bdim : ndarray of int64, shape (R,)
        One row per bounded coordinate of every box: its state index,
    blo, bhi : ndarray, shape (R,)
        and its bounds (a point violates the union of boxes iff it violates some row).
    """

    centers: np.ndarray
    radii: np.ndarray
    cdims: np.ndarray
    bdim: np.ndarray
    blo: np.ndarray
    bhi: np.ndarray


class StateGrid(NamedTuple):
    """ID-VI's state grid over the planning coordinates.

    Attributes
    ----------
    nodes : ndarray, shape (K, k)
        The nodes evaluated and scored (the grid's points, or a prefix of them for a warm-up).
    lower, upper, spacing : ndarray, shape (k,)
    counts, strides : ndarray of int64, shape (k,)
        Nodes per axis and the flat-index stride of each axis (C order).
    """

    nodes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    spacing: np.ndarray
    counts: np.ndarray
    strides: np.ndarray


class Evaluation(NamedTuple):
    """Settings of the value evaluation (eq. 8 and eq. 15).

    Attributes
    ----------
    tol : float
        Stop when a sweep changes V by less.
    max_sweeps : int
    penalty : float
        The value of a bad node and the cap of V.
    reach_tol : float
        A point within this distance of the command has reached it.
    """

    tol: float
    max_sweeps: int
    penalty: float
    reach_tol: float


class Lookahead(NamedTuple):
    """Settings of the eq. 9 / 16 lookahead and its pruning bound.

    Attributes
    ----------
    max_steps : int
        Longest rollout.
    prune : bool
        Whether the plan kernels may prune (they also need V >= 0 at every candidate).
    stage_floor : float
        A lower bound of every stage cost (T for minimum time, 0 otherwise).
    step_reach : float
        A bound of the planning displacement of one step (inf: unknown).
    """

    max_steps: int
    prune: bool
    stage_floor: float
    step_reach: float


class PcpLine(NamedTuple):
    """ID-VMC-VI's line of PCP nodes.

    Attributes
    ----------
    v_nodes : ndarray, shape (K,)
        The PCP parameter of each node, ``0 .. v_max``.
    v_max : float
    """

    v_nodes: np.ndarray
    v_max: float


class ValueGrid(NamedTuple):
    """The grid a VI kernel interpolates V on (the state grid, or it unrolled over periodic axes).

    Attributes
    ----------
    lower, spacing : ndarray, shape (n,)
    counts, strides : ndarray of int64, shape (n,)
        Nodes per axis and the flat-index stride of each axis (C order).
    """

    lower: np.ndarray
    spacing: np.ndarray
    counts: np.ndarray
    strides: np.ndarray


class Bellman(NamedTuple):
    """The scalars and target of eq. 4 in a VI kernel.

    Attributes
    ----------
    z_d : ndarray, shape (n,)
        The target: a next state within ``reach_tol`` of it has V = 0.
    reach_tol : float
    penalty : float
        V of a next state off the grid (or across a constraint).
    dt : float
        The time step T of ``T (l_x + l_u)`` (``system.dt``).
    """

    z_d: np.ndarray
    reach_tol: float
    penalty: float
    dt: float


class ActionSet(NamedTuple):
    """The action grid of VI.

    Attributes
    ----------
    actions : ndarray, shape (A, m)
    control_cost : ndarray, shape (A,)
        ``l_u`` of every action.
    """

    actions: np.ndarray
    control_cost: np.ndarray


class SharedG(NamedTuple):
    """For a G shared by every state (:func:`~vmcdp_cli.planning.kernels.action_tree.shared_displacements`).

    Attributes
    ----------
    displacement : ndarray, shape (A, n)
        ``G u_a`` of every action.
    block_centre, block_half : ndarray, shape (B, n)
        The box ``G [u_lo, u_hi]`` of every action block (round-off margin included).
    """

    displacement: np.ndarray
    block_centre: np.ndarray
    block_half: np.ndarray


def kernel_array(a, dtype=float) -> np.ndarray:
    """``a`` as the one array type the VI kernels are specialised for: C-contiguous, writable, ``dtype``.

    numba compiles a separate specialisation for every argument type, and a read-only array
    (``Grid.lower``, a broadcast ``G``) is a different type from a writable one; each costs a full
    cold compile of the branch-and-bound kernel. Copies only what is not already of that type.
    """
    return np.require(a, dtype=dtype, requirements=("C", "W", "A"))


def value_grid(grid) -> ValueGrid:
    """:class:`ValueGrid` of a :class:`~vmcdp_cli.model.grid.Grid`, every array a :func:`kernel_array`."""
    return ValueGrid(kernel_array(grid.lower), kernel_array(grid.spacing), kernel_array(grid.nodes, np.int64),
                     kernel_array(grid.strides, np.int64))  # fmt: skip


def bellman(z_d, settings, system) -> Bellman:
    """:class:`Bellman` of the target ``z_d`` (n,), the settings' reach_tol and penalty, and ``system.dt``."""
    return Bellman(kernel_array(z_d), float(settings.reach_tol), float(settings.penalty), float(system.dt))


def kernel_system(system, consts, plan_dims) -> KernelSystem:
    """:class:`KernelSystem` of ``system``: its ``make_aux`` constants ``consts`` (c,), ``plan_dims`` (k,) and ``system.dt`` now."""
    return KernelSystem(
        np.asarray(consts, dtype=float), np.asarray(plan_dims, dtype=np.int64), float(system.dt), int(system.n),
        int(system.m),
    )  # fmt: skip


def stage_cost(cost, k: int, m: int) -> StageCost:
    """:class:`StageCost` of ``cost``: its quadratic weights, or zeros of shape (k, k), (m, m)."""
    weights = cost.weights()
    if weights is not None:
        return StageCost(np.asarray(weights[0], float), np.asarray(weights[1], float))
    return StageCost(np.zeros((k, k)), np.zeros((m, m)))


def constraint_arrays(items) -> Constraints:
    """:class:`Constraints` of the circles and state boxes among ``items`` (others are not looked at)."""
    obs = [c for c in items if isinstance(c, CircleObstacle)]
    boxes = [c for c in items if isinstance(c, StateBox)]
    rows = [(d, lo, hi) for b in boxes for d, lo, hi in zip(b.dims, b.lower, b.upper)]
    return Constraints(
        np.array([o.center for o in obs], dtype=float).reshape(-1, 2),
        np.array([o.radius for o in obs], dtype=float),
        np.array([o.dims for o in obs], dtype=np.int64).reshape(-1, 2),
        np.array([r[0] for r in rows], dtype=np.int64),
        np.array([r[1] for r in rows], dtype=float),
        np.array([r[2] for r in rows], dtype=float),
    )


def state_grid(grid, nodes) -> StateGrid:
    """:class:`StateGrid` of ``grid`` (a :class:`~vmcdp_cli.model.grid.Grid`) with ``nodes`` (K, k)."""
    return StateGrid(
        np.ascontiguousarray(nodes, dtype=float), np.asarray(grid.lower, float), np.asarray(grid.upper, float),
        np.asarray(grid.spacing, float), np.asarray(grid.nodes, dtype=np.int64),
        np.asarray(grid.strides, dtype=np.int64),
    )  # fmt: skip


def evaluation(settings) -> Evaluation:
    """:class:`Evaluation` of the solver settings."""
    return Evaluation(float(settings.tol), int(settings.max_sweeps), float(settings.penalty), float(settings.reach_tol))


def lookahead(max_steps: int, prune: bool, prune_bound: tuple[float, float]) -> Lookahead:
    """:class:`Lookahead` of ``max_steps``, ``prune`` and ``prune_bound = (stage_floor, step_reach)``."""
    return Lookahead(int(max_steps), bool(prune), float(prune_bound[0]), float(prune_bound[1]))


def pcp_line(v_nodes, v_max: float) -> PcpLine:
    """:class:`PcpLine` of the PCP parameters ``v_nodes`` (K,) and ``v_max``."""
    return PcpLine(np.asarray(v_nodes, dtype=float), float(v_max))
