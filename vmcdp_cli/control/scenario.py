"""The scenario: a problem plus the closed-loop settings a simulation or a :class:`Controller` needs.

A :class:`Scenario` holds numbers and plain values only; it knows nothing of the YAML schema
(:mod:`vmcdp_cli.spec` builds one from a validated config, :func:`vmcdp_cli.load` reads one from a
file). The resolved config it came from is kept as a plain dict (:attr:`Scenario.config`), for the
``config.yaml`` a run directory holds and for comparing two runs' configs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.model.plant import GymPlantSettings
from vmcdp_cli.model.problem import Problem

if TYPE_CHECKING:  # pragma: no cover - typing only
    from vmcdp_cli.control.controller import Controller


@dataclass(frozen=True)
class SimulationSettings:
    """How a closed loop judges arrival and when it gives up (``simulation.*`` of a config).

    Attributes
    ----------
    target_tol : float
        Distance to the command (over the tracked planning coordinates) that counts as arrival.
    stop_at_target : bool
        Stop the run at the first arrival at the final command.
    max_off_grid_steps : int
        A grid method's run fails after this many consecutive steps with the state off the grid.
    """

    target_tol: float
    stop_at_target: bool
    max_off_grid_steps: int


@dataclass(frozen=True)
class Scenario:
    """A problem plus the closed-loop settings the simulator needs.

    Attributes
    ----------
    name : str
        The config's ``name``.
    paper_reference : str or None
        Key of the paper table the problem reproduces (``configs/paper_tables.yaml``), if any.
    methods : tuple of str
        The config's methods, in order.
    config : dict
        The resolved config as plain JSON-compatible values (what ``config.yaml`` of a run holds).
    problem : Problem
        System, cost, constraints, grids, PCP and solver settings.
    theta_true, theta_initial : ndarray, shape (p,)
        The plant's true parameters and the adaptation's initial estimate.
    adaptation : AdaptationRule
        The guarded eq. 40 update.
    command_times : ndarray, shape (J,)
        Times at which the command changes (ascending, the first at 0).
    command_values : ndarray, shape (J, k)
        The command (a state-to-reach in planning coordinates) from each of those times on.
    initial_state : ndarray, shape (n,)
    steps : int
        Closed-loop steps of a full run (``simulation.horizon / simulation.dt``).
    reference_point : ndarray, shape (k,), or None
        The fixed reference point of the VMC line, when the reference rule has one.
    simulation : SimulationSettings
    max_consecutive_rejections : int
        A run fails after this many refused adaptation updates in a row.
    waypoints : ndarray, shape (W, k)
        States-to-reach passed in order before the command applies.
    error_dims : tuple of int
        Tracked planning coordinates (errors and arrival); empty means all.
    plant : GymPlantSettings or None
        A gymnasium environment as the plant (``plant: {kind: gymnasium}``, issue 27); None: the config's
        own system with ``theta_true`` (``plant: {kind: model}``).
    constants : dict of str to float
        The system's named constants (the plant's maps may use them).
    """

    name: str
    paper_reference: str | None
    methods: tuple[str, ...]
    config: dict[str, Any]
    problem: Problem
    theta_true: np.ndarray
    theta_initial: np.ndarray
    adaptation: AdaptationRule
    command_times: np.ndarray
    command_values: np.ndarray
    initial_state: np.ndarray
    steps: int
    reference_point: np.ndarray | None
    simulation: SimulationSettings
    max_consecutive_rejections: int
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    error_dims: tuple[int, ...] = ()
    plant: GymPlantSettings | None = None
    constants: dict[str, float] = field(default_factory=dict)

    def command(self, t: float) -> np.ndarray:
        """The config's command schedule at time ``t``.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ndarray, shape (k,)
            The last command step issued at or before ``t`` (the first one before it is issued).
        """
        j = int(np.searchsorted(self.command_times, t + 1e-12, side="right") - 1)
        return self.command_values[max(j, 0)]

    def config_yaml(self) -> str:
        """The resolved config as YAML text (the ``config.yaml`` of a run directory)."""
        return yaml.safe_dump(self.config, sort_keys=False)

    def controller(self, method: str, planner=None) -> Controller:
        """A :class:`~vmcdp_cli.control.controller.Controller` of ``method`` on this scenario.

        Parameters
        ----------
        method : str
            One of :data:`vmcdp_cli.planning.METHODS`.
        planner : Planner, optional
            Plan with this planner instead of the method's own (the exported C controller).
        """
        from vmcdp_cli.control.controller import Controller

        return Controller(self, method, planner)
