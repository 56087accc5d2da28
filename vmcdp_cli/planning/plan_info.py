"""What one planning step did: the record every planner returns beside its control."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)  # built every planning step: slots make that ~2x cheaper
class PlanInfo:
    """What one planning step did.

    Attributes
    ----------
    sweeps : int
        Value-iteration sweeps run.
    converged : bool
        Whether the sweeps met ``tol`` before ``max_sweeps``.
    lookahead_steps : int
        l of the chosen candidate (0 for VI, which has no lookahead).
    target : ndarray or None
        Chosen state-to-reach (planning coordinates).
    feasible : bool
        False when no candidate was reachable and the constraint-safe
        fallback chose the control instead.
    pcp : float
        Chosen PCP value (ID-VMC-VI), NaN otherwise.
    degenerate : bool
        ID-VMC-VI only: the VMC line had zero length.
    reference : ndarray or None
        ID-VMC-VI only: the VMC reference state used (planning coordinates).
    """

    sweeps: int = 0
    converged: bool = True
    lookahead_steps: int = 0
    target: np.ndarray | None = None
    feasible: bool = True
    pcp: float = float("nan")
    degenerate: bool = False
    reference: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
