"""``solver.id_steps`` resolved before the system is constructed: the ID-law diagnosis and the r it gives.

``auto`` means 1 where G has rank n (the paper's eq. 7 reaches every nearby state), else the
controllability index. Both are read off the system's dynamics
(:class:`~vmcdp_cli.model.systems.expression_dynamics.ExpressionDynamics`,
:class:`~vmcdp_cli.model.systems.linear.LinearDynamics`), which exist before the system does, so that
the system is constructed once, with its r (:func:`vmcdp_cli.spec.build.build_system`).
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.grid import Grid
from vmcdp_cli.spec.schema import ConfigSpec


def diagnosable(spec: ConfigSpec, n: int, p: int) -> bool:
    """Whether the diagnosis can be computed: the grid, initial state, commands and the initial estimate
    have the lengths of an ``n``-state system with ``p`` parameters and the grid is not empty.

    Where not, a cross-field rule of :mod:`vmcdp_cli.spec.checks` reports the field, so the r resolved
    without the diagnosis (1) never reaches a scenario.
    """
    g = spec.grid
    if len(g.lower) != n or len(g.upper) != n or (isinstance(g.nodes, list) and len(g.nodes) != n):
        return False
    if np.any(np.asarray(g.upper) <= np.asarray(g.lower)):
        return False
    if len(spec.simulation.initial_state) != n or any(len(st.value) != n for st in spec.command.steps):
        return False
    return p == 0 or len(spec.adaptation.initial_estimate) == p


def id_law_diagnosis(spec: ConfigSpec, dynamics):
    """Rank of G and the controllability index at sampled grid nodes, the initial state and the commands.

    Parameters
    ----------
    spec : ConfigSpec
    dynamics : ExpressionDynamics, LinearDynamics or ControlAffineSystem
        The F and G to diagnose (anything with ``n``, ``m``, ``p``, the control box, ``drift``,
        ``input_matrix``, ``state_jacobian``, ``step`` and ``state_difference``).

    Returns
    -------
    RankDiagnosis or None
        At the initial estimate of the parameters. None for a system with a hand-written law toward
        planning coordinates smaller than the state (``skid_steer``): the diagnosis is about planning
        the whole state.
    """
    from vmcdp_cli.model.multistep import diagnose, sample_states

    plan_dims = getattr(dynamics, "plan_dims", None)  # dynamics objects plan their whole state
    if plan_dims is not None and len(plan_dims) != dynamics.n:
        return None
    grid = Grid.uniform(spec.grid.lower, spec.grid.upper, spec.grid.nodes)
    extra = np.vstack([np.asarray(spec.simulation.initial_state, float)[None]]
                      + [np.asarray(st.value, float)[None] for st in spec.command.steps]
                      + [np.asarray(wp, float)[None] for wp in spec.command.waypoints
                         if len(wp) == dynamics.n])  # fmt: skip
    theta = np.asarray(spec.adaptation.initial_estimate if dynamics.p else [], dtype=float)
    # G's rank at sampled nodes and the operating points; the index at the operating points, about their
    # steady controls (issue 24: a quadrotor is controllable at hover, not at zero thrust)
    return diagnose(dynamics, sample_states(grid, np.zeros((0, dynamics.n))), theta, operating=extra)


def resolve_id_steps(spec: ConfigSpec, diagnosis) -> int:
    """The r the ID law uses: ``solver.id_steps``, with ``auto`` as 1 where G has rank n, else the index."""
    setting = spec.solver.id_steps
    if setting != "auto":
        return int(setting)
    if diagnosis is None or diagnosis.invertible or diagnosis.index is None:
        return 1
    return int(diagnosis.index)


def system_id_steps(spec: ConfigSpec, dynamics) -> int:
    """The r to construct the system with, from its dynamics (None for a built-in system).

    A built-in system has its own one-step law: 1 (``solver.id_steps`` > 1 with one is refused by
    :func:`vmcdp_cli.spec.checks.check_consistency`). ``auto`` is diagnosed only where
    :func:`diagnosable`; elsewhere the spec is refused by a cross-field rule anyway.
    """
    if dynamics is None:
        return 1
    if spec.solver.id_steps != "auto":
        return resolve_id_steps(spec, None)
    diagnosis = id_law_diagnosis(spec, dynamics) if diagnosable(spec, dynamics.n, dynamics.p) else None
    return resolve_id_steps(spec, diagnosis)
