"""A fully built optimal-control problem: what every solver and the simulator take.

:class:`Problem` is immutable. It is built from a validated config by
:func:`vmcdp_cli.spec.build.build_scenario`, or directly in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vmcdp_cli.model.constraints import ConstraintSet
from vmcdp_cli.model.costs import Cost
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.reference import ReferenceRule
from vmcdp_cli.model.systems.base import ControlAffineSystem


@dataclass(frozen=True)
class SolverSettings:
    """Settings shared by the three solvers.

    Attributes
    ----------
    tol : float
        Stop value iteration when ``max |V_j - V_{j-1}| < tol``.
    max_sweeps : int
        ... or after this many sweeps (then ``converged`` is False).
    warm_start : bool
        Start each planning step's value iteration from the previous step's V.
    penalty : float
        Value of a constraint-violating node or of leaving the grid; V is capped at it.
    lookahead_max_steps : int
        A candidate not reached within this many steps costs +inf.
    reach_tol : float
        A state within this distance of a candidate (lookahead) or of the target
        (value iteration) counts as having reached it.
    chunk_bytes : int
        Working-memory budget of one VI chunk of (state, action) pairs.
    lookahead_prune : bool
        Drop lookahead rollouts that an admissible bound shows cannot win.
    backend : {"numba", "numpy"}
        Compiled kernels where a solver has them, or the plain numpy reference.
    vi_scheme : {"modified_policy_iteration", "value_iteration"}
        Classical VI's iteration (config ``solver.vi.scheme``): greedy improvement sweeps each followed by
        evaluation sweeps of the greedy policy, or full Bellman sweeps only (the reference).
    vi_evaluation_sweeps : int
        Most evaluation sweeps after an improvement sweep (``solver.vi.evaluation_sweeps``).
    """

    tol: float = 1e-6
    max_sweeps: int = 1000
    warm_start: bool = True
    penalty: float = 1e3
    lookahead_max_steps: int = 60
    reach_tol: float = 1e-6
    chunk_bytes: int = 32 * 2**20
    backend: str = "numba"
    lookahead_prune: bool = True
    vi_scheme: str = "modified_policy_iteration"
    vi_evaluation_sweeps: int = 20


@dataclass(frozen=True)
class NMPCSettings:
    """Settings of the ``nmpc`` baseline (config section ``nmpc:``).

    Attributes
    ----------
    horizon : int
        Prediction steps N of the multiple-shooting problem.
    terminal_weight : float
        Terminal cost ``terminal_weight * T * l_x(x_N)`` (the stage state cost, weighted).
    max_iter : int
        Iteration limit per planning step of IPOPT and FATROP; of the real-time iteration's first
        step, which iterates its SQP steps to convergence (every later step takes one).
    tol : float
        Convergence tolerance of IPOPT and FATROP; of the real-time iteration's first step, the
        largest SQP step (max norm) that counts as converged.
    constraint_tol : float
        A solution IPOPT or FATROP did not certify is still used when its largest constraint
        violation is below this.
    obstacle_margin : float
        Clearance added to every obstacle radius in the predictions (room for model error).
    solver : {"ipopt", "fatrop", "sqp_rti"}
        How method ``nmpc`` solves its program: IPOPT or FATROP to convergence, or the real-time
        iteration (one Gauss-Newton SQP step per planning step). ``nmpc-fatrop`` and ``nmpc-rti``
        pin FATROP and the real-time iteration whatever this says.
    qp_solver : {"hpipm", "qpoases", "osqp"}
        CasADi QP plugin of the real-time iteration.
    """

    horizon: int = 10
    terminal_weight: float = 1.0
    max_iter: int = 100
    tol: float = 1e-8
    constraint_tol: float = 1e-6
    obstacle_margin: float = 0.0
    solver: str = "ipopt"
    qp_solver: str = "hpipm"


@dataclass(frozen=True)
class Problem:
    """Everything that defines one planning problem.

    Attributes
    ----------
    system : ControlAffineSystem
    cost : Cost
        The stage cost (:class:`vmcdp_cli.model.costs.Cost`); it takes T from ``system.dt``.
    constraints : ConstraintSet
    state_grid : Grid
        Grid over the planning coordinates (VI, ID-VI).
    action_grid : Grid or None
        Grid over the controls (VI only).
    pcp_nodes : int
        Number of PCP nodes of ID-VMC-VI, uniformly spaced on [0, v_max].
    v_max : float
    reference : ReferenceRule
        How the VMC reference state is chosen.
    settings : SolverSettings
    nmpc : NMPCSettings
        Settings of the nmpc baseline.
    """

    system: ControlAffineSystem
    cost: Cost
    constraints: ConstraintSet
    state_grid: Grid
    action_grid: Grid | None
    pcp_nodes: int
    v_max: float
    reference: ReferenceRule
    settings: SolverSettings = field(default_factory=SolverSettings)
    nmpc: NMPCSettings = field(default_factory=NMPCSettings)

    def pcp_values(self) -> np.ndarray:
        """The PCP nodes, shape (pcp_nodes,)."""
        return np.linspace(0.0, self.v_max, self.pcp_nodes)
