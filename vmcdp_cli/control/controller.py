"""The controller: one method planning on a scenario one step at a time, in anybody's loop.

A :class:`Controller` is what Algorithm 1 does at each step, without the plant: :meth:`Controller.act`
plans a control on the current parameter estimate toward the command (by default the first waypoint
not yet reached, then the config's schedule at ``t``), and :meth:`Controller.observe`, given the state
that control led to, takes one guarded eq. 40 step of the estimate and advances the waypoints. The
closed-loop simulator (:mod:`vmcdp_cli.experiment.simulate`) is a client of this class; a user's own
simulator, notebook or robot loop is another::

    controller = scenario.controller("id-vmc-vi")
    x = scenario.initial_state
    for step in range(scenario.steps):
        u = controller.act(x, t=step * dt)
        x_next = plant(x, u)
        controller.observe(x, u, x_next)
        x = x_next
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from vmcdp_cli.control.value_function import ValueFunction, value_function
from vmcdp_cli.errors import ControllerStateError
from vmcdp_cli.model.tracking import tracking_error
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.base import Planner
from vmcdp_cli.planning.plan_info import PlanInfo


@dataclass(frozen=True)
class StepInfo:
    """What the last :meth:`Controller.act` (and the :meth:`Controller.observe` after it) did.

    Attributes
    ----------
    plan : PlanInfo
        The planner's record: the chosen state-to-reach (``plan.target``), the PCP node (``plan.pcp``),
        sweeps, convergence, lookahead steps, feasibility.
    command : ndarray, shape (k,)
        The command the control was planned toward (planning coordinates).
    plan_s : float
        Seconds spent in the planner (``time.perf_counter`` around the planning call only).
    fallback : str
        Which fallback chose the control: the ID methods name theirs; any other infeasible plan
        says ``"no feasible plan"``; empty when the method's own plan was applied.
    rejection : str
        Why :meth:`Controller.observe` refused the eq. 40 step (empty when it was taken, or before
        ``observe`` was called).
    """

    plan: PlanInfo
    command: np.ndarray
    plan_s: float
    fallback: str
    rejection: str = ""


def fallback_name(info: PlanInfo) -> str:
    """The fallback that chose a plan's control (``""`` when the method's own plan was applied)."""
    return str(info.extra.get("fallback", "") or ("" if info.feasible else "no feasible plan"))


class Controller:
    """``method`` planning on ``scenario``, one control per call, with on-line adaptation.

    Parameters
    ----------
    scenario : Scenario
        The problem; its true parameters are never read (only the plant knows them).
    method : str
        One of :data:`vmcdp_cli.planning.METHODS` (``"vi"``, ``"id-vi"``, ``"id-vmc-vi"``, the baselines).
    planner : Planner, optional
        Plan with this planner instead of the method's own (the exported C controller of
        ``--backend c``, :class:`vmcdp_cli.export.library.CPlanner`).

    Raises
    ------
    ConfigError
        An unknown method.
    """

    # ``Scenario`` is not imported: control.scenario imports this module (Scenario.controller)
    def __init__(self, scenario: "Scenario", method: str, planner: Planner | None = None):  # noqa: F821
        self.scenario = scenario
        self.method = method
        self._planner = make_planner(method, scenario.problem) if planner is None else planner
        system = scenario.problem.system
        k = len(system.plan_dims)
        self._waypoints = scenario.waypoints.reshape(-1, k)
        self._dims = scenario.error_dims or tuple(range(k))
        self._theta_hat = self._initial_estimate()
        self._next_waypoint = 0
        self._steps = 0
        self._last: StepInfo | None = None
        self._observed = True

    def _initial_estimate(self) -> np.ndarray:
        theta = self.scenario.theta_initial.copy()
        theta.flags.writeable = False
        return theta

    @property
    def planner(self) -> Planner:
        """The planner behind the controller (its ``table_bytes`` and ``search_space_nodes``)."""
        return self._planner

    @property
    def theta_hat(self) -> np.ndarray:
        """The current parameter estimate, shape (p,), read-only (a new array after each accepted step)."""
        return self._theta_hat

    @property
    def last_info(self) -> StepInfo | None:
        """What the last :meth:`act` did (None before the first one)."""
        return self._last

    @property
    def waypoint(self) -> int:
        """Index of the first waypoint not yet reached, or -1 when every waypoint has been passed."""
        return self._next_waypoint if self._next_waypoint < len(self._waypoints) else -1

    @property
    def steps(self) -> int:
        """Steps observed since construction or the last :meth:`reset`."""
        return self._steps

    def reset(self) -> None:
        """Return to the fresh state: the initial estimate, the first waypoint, a planner without warm start."""
        self._planner.reset()
        self._theta_hat = self._initial_estimate()
        self._next_waypoint = 0
        self._steps = 0
        self._last = None
        self._observed = True

    def command_at(self, t: float) -> np.ndarray:
        """The default command at time ``t``: the first waypoint not yet reached, then the schedule at ``t``.

        Returns
        -------
        ndarray, shape (k,)
        """
        if self._next_waypoint < len(self._waypoints):
            return self._waypoints[self._next_waypoint]
        return self.scenario.command(t)

    def _time(self, t: float | None) -> float:
        return self._steps * self.scenario.problem.system.dt if t is None else float(t)

    def warm_up(self, x: np.ndarray, command: np.ndarray | None = None, t: float | None = None) -> None:
        """Compile the planner's kernels on these inputs, so that the first :meth:`act` is not slowed by it.

        The planner's state is left untouched.

        Parameters
        ----------
        x : ndarray, shape (n,)
        command, t
            As for :meth:`act`.
        """
        z_d = self.command_at(self._time(t)) if command is None else np.asarray(command, dtype=float)
        self._planner.warm_up(np.asarray(x, dtype=float), z_d, self._theta_hat)

    def value_function(self, x: np.ndarray, command: np.ndarray | None = None, t: float | None = None) -> ValueFunction:
        """The method's value function at state ``x`` on the current estimate, toward the command of :meth:`act`.

        Computed by a fresh planner, so the controller's own warm start is left as it was
        (:func:`vmcdp_cli.control.value_function.value_function`).

        Raises
        ------
        ConfigError
            A method without a value-function table (the baselines).
        """
        z_d = self.command_at(self._time(t)) if command is None else np.asarray(command, dtype=float)
        return value_function(self.scenario, self.method, x, z_d, self._theta_hat)

    def act(self, x: np.ndarray, command: np.ndarray | None = None, t: float | None = None) -> np.ndarray:
        """Plan the control to apply at state ``x`` on the current estimate.

        Parameters
        ----------
        x : ndarray, shape (n,)
            The measured state.
        command : ndarray, shape (k,), optional
            The state-to-go (planning coordinates). Default: the first waypoint not yet reached,
            then the config's command schedule at ``t``.
        t : float, optional
            Time of the step, s; default ``steps * dt`` (the steps observed so far).

        Returns
        -------
        ndarray, shape (m,)
            The control; :attr:`last_info` says how it was chosen.

        Raises
        ------
        NoSafeControlError
            No admissible control keeps the nominal step clear of the state constraints.
        """
        z_d = self.command_at(self._time(t)) if command is None else np.asarray(command, dtype=float)
        start = time.perf_counter()
        u, info = self._planner.plan(x, z_d, self._theta_hat)
        elapsed = time.perf_counter() - start
        self._last = StepInfo(info, z_d, elapsed, fallback_name(info))
        self._observed = False
        return np.asarray(u, dtype=float)

    def observe(self, x: np.ndarray, u: np.ndarray, x_next: np.ndarray) -> str:
        """Learn from one executed step: one guarded eq. 40 step of the estimate, and the waypoint progress.

        Parameters
        ----------
        x : ndarray, shape (n,)
            The state the last :meth:`act` planned at.
        u : ndarray, shape (m,)
            The control applied.
        x_next : ndarray, shape (n,)
            The measured state the step led to.

        Returns
        -------
        str
            Empty when the step was taken, else why the guard refused it (the estimate is kept).

        Raises
        ------
        ControllerStateError
            No :meth:`act` since the last ``observe`` (the step to learn from is unknown).
        """
        if self._last is None or self._observed:
            raise ControllerStateError("observe() needs the act() that chose the control it learns from")
        scenario = self.scenario
        system = scenario.problem.system
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        x_next = np.asarray(x_next, dtype=float)
        x_pred = system.step(x[None], u[None], self._theta_hat)[0]
        theta_new, rejected = scenario.adaptation.update(system, self._theta_hat, x, self._last.plan.target, x_next, x_pred)
        self._theta_hat = theta_new
        self._last = dataclasses.replace(self._last, rejection=rejected)
        self._observed = True
        self._steps += 1
        if self._next_waypoint < len(self._waypoints):
            error = float(tracking_error(system, system.project(x_next), self._waypoints[self._next_waypoint], self._dims))
            if error <= scenario.simulation.target_tol:
                self._next_waypoint += 1
        return rejected
