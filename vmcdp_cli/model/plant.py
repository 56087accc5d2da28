"""A gymnasium environment as the plant of the closed loop (issue 27): its settings, its maps, its adapter.

``plant: {kind: gymnasium}`` replaces vmcdp's own model of the plant by an environment somebody else
wrote. The controller still plans on the config's system; the environment is only stepped:

* the **observation map** gives the state vmcdp plans at from an observation: one expression per state
  over ``obs0 ... obsK`` (``atan2(obs1, obs0)`` recovers Pendulum-v1's angle from its cosine and sine),
  parsed by the same whitelisted parser as the system (:func:`vmcdp_cli.expr.expressions.parse`);
* the **action map** gives the action vector from the control: one expression per action entry over the
  control names (default: the controls in order).

gymnasium is an optional extra, imported on first use only; asking for a gymnasium plant without it is a
:class:`~vmcdp_cli.errors.ConfigError` that names the install command.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.expr.expressions import ExpressionError, evaluate, parse

#: How to install the optional gymnasium extra.
GYM_INSTALL = "pip install 'vmcdp[gym]' (from a checkout: pip install -e '.[gym]')"


@dataclass(frozen=True)
class GymPlantSettings:
    """The ``plant:`` section of a gymnasium plant, free of the YAML schema.

    Attributes
    ----------
    env_id : str
        The environment id (``Pendulum-v1``).
    make_kwargs : dict
        Keyword arguments of ``gymnasium.make``.
    episodes : int
        Episodes per method.
    seed : int
        Episode ``i`` resets with ``seed + i``.
    max_episode_steps : int or None
        ``gymnasium.make``'s time limit (None: the environment's registered one).
    observation : tuple of str
        One expression per state over ``obs0 ... obsK``.
    action : tuple of str or None
        One expression per action entry over the control names; None: the controls in order.
    solved_return : float or None
        An episode is solved when its return reaches this; None: the environment's ``reward_threshold``.
    trajectory_episodes : int or None
        ``trajectory.csv`` keeps the per-step rows of each method's first this many episodes; None: all.
    """

    env_id: str
    make_kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: int = 1
    seed: int = 0
    max_episode_steps: int | None = None
    observation: tuple[str, ...] = ()
    action: tuple[str, ...] | None = None
    solved_return: float | None = None
    trajectory_episodes: int | None = None

    def recorded(self, row: dict) -> bool:
        """Whether a trajectory row goes to ``trajectory.csv`` (its episode is among the first
        :attr:`trajectory_episodes`)."""
        return self.trajectory_episodes is None or int(row.get("episode", 0)) < self.trajectory_episodes

    def episode_seed(self, episode: int) -> int:
        """The seed episode ``episode`` (from 0) resets with."""
        return self.seed + int(episode)


def import_gymnasium():
    """The gymnasium module, or a :class:`ConfigError` at ``plant.kind`` naming the install command."""
    try:
        import gymnasium
    except ImportError:
        raise ConfigError.single(
            "plant.kind", f"a gymnasium plant needs the gymnasium package, which is not installed: {GYM_INSTALL}"
        ) from None
    return gymnasium


class ExpressionMap:
    """A vector of whitelisted expressions over named inputs: the observation or the action map.

    Parameters
    ----------
    exprs : sequence of str or float, length d
    names : sequence of str
        The input names the expressions may use (``obs0 ...`` or the control names), in input order.
    where : str
        The field path of the map (for errors: ``plant.observation``).
    constants : dict of str to float, optional
        Named constants the expressions may use (the system's).

    Raises
    ------
    ConfigError
        ``<where>.<i>``: an expression that does not parse or uses an unknown name.
    """

    def __init__(self, exprs, names, where: str, constants: dict[str, float] | None = None):
        self.names = tuple(names)
        self._symbols = [sp.Symbol(f"in_{i}", real=True) for i in range(len(self.names))]
        symbols: dict[str, object] = {name: sp.Float(v) for name, v in (constants or {}).items()}
        symbols.update(dict(zip(self.names, self._symbols)))
        problems = []
        self.trees = []
        for i, e in enumerate(exprs):
            try:
                self.trees.append(parse(e, symbols))
            except ExpressionError as exc:
                problems.append((f"{where}.{i}", str(exc)))
        if problems:
            raise ConfigError(problems)

    def __len__(self) -> int:
        return len(self.trees)

    def __call__(self, values) -> np.ndarray:
        """The map at one input vector, shape (len(names),) -> (d,), as float64."""
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        vals = {s: v[i : i + 1] for i, s in enumerate(self._symbols)}
        return np.array([float(evaluate(t, vals, (1,))[0]) for t in self.trees], dtype=np.float64)


def _box_size(space, what: str, where: str) -> int:
    shape = getattr(space, "shape", None)
    if type(space).__name__ != "Box" or shape is None or len(shape) != 1:
        raise ConfigError.single(where, f"the environment's {what} space is {space}; vmcdp drives 1-D Box spaces only")
    return int(shape[0])


class GymPlant:
    """One gymnasium environment, stepped through the maps: what the closed loop of a gymnasium plant drives.

    Parameters
    ----------
    settings : GymPlantSettings
    state_names, control_names : sequence of str
        The system's n states and m controls.
    constants : dict of str to float, optional
        The system's constants (the maps may use them).

    Attributes
    ----------
    env : gymnasium.Env
    observation_map, action_map : ExpressionMap
    reward_threshold : float or None
        ``settings.solved_return``, else the environment's registered ``reward_threshold``.
    dt : float or None
        The environment's own time step where it has one (``env.unwrapped.dt``).

    Raises
    ------
    ConfigError
        gymnasium missing (``plant.kind``), an unknown id (``plant.id``), arguments ``gymnasium.make`` refuses
        (``plant.make_kwargs``), a map of the wrong length or with a bad expression (``plant.observation``,
        ``plant.action``), spaces that are not 1-D boxes.
    """

    def __init__(self, settings: GymPlantSettings, state_names, control_names, constants=None):
        gym = import_gymnasium()
        self.settings = settings
        registry = gym.envs.registry
        if settings.env_id not in registry:
            close = difflib.get_close_matches(settings.env_id, list(registry), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError.single("plant.id", f"unknown gymnasium environment {settings.env_id!r}{hint}")
        kwargs = dict(settings.make_kwargs)
        if settings.max_episode_steps is not None:
            kwargs["max_episode_steps"] = settings.max_episode_steps
        try:
            self.env = gym.make(settings.env_id, **kwargs)
        except (TypeError, ValueError, gym.error.Error) as exc:
            raise ConfigError.single("plant.make_kwargs", f"gymnasium.make({settings.env_id!r}) refused them: {exc}") from None
        try:
            k = _box_size(self.env.observation_space, "observation", "plant.observation")
            a = _box_size(self.env.action_space, "action", "plant.action")
            n, m = len(state_names), len(control_names)
            if len(settings.observation) != n:
                raise ConfigError.single("plant.observation", f"needs one expression per state ({n}: "
                                         f"{', '.join(state_names)}), got {len(settings.observation)}")  # fmt: skip
            self.observation_map = ExpressionMap(settings.observation, [f"obs{i}" for i in range(k)],
                                                 "plant.observation", constants)  # fmt: skip
            action = settings.action if settings.action is not None else tuple(control_names)
            if len(action) != a:
                field_path = "plant.action" if settings.action is not None else "plant"
                raise ConfigError.single(field_path, f"the environment takes {a} action entries; the action map "
                                         f"gives {len(action)} (default: the {m} controls; write plant.action)")  # fmt: skip
            self.action_map = ExpressionMap(action, list(control_names), "plant.action", constants)
        except ConfigError:
            self.env.close()
            raise
        spec = getattr(self.env, "spec", None)
        registered = getattr(spec, "reward_threshold", None)
        self.reward_threshold = settings.solved_return if settings.solved_return is not None else registered
        dt = getattr(self.env.unwrapped, "dt", None)
        self.dt = float(dt) if isinstance(dt, (int, float)) else None
        self._action_dtype = getattr(self.env.action_space, "dtype", np.float32)

    def reset(self, episode: int) -> tuple[np.ndarray, np.ndarray]:
        """Reset for episode ``episode`` (seed ``settings.seed + episode``): ``(state (n,), observation (K,))``."""
        obs, _ = self.env.reset(seed=self.settings.episode_seed(episode))
        return self.observation_map(obs), np.asarray(obs, dtype=np.float64)

    def action(self, u: np.ndarray) -> np.ndarray:
        """The action vector of control ``u`` (m,), in the action space's dtype."""
        return np.asarray(self.action_map(u), dtype=self._action_dtype)

    def step(self, u: np.ndarray) -> tuple[np.ndarray, float, bool, bool, np.ndarray]:
        """Apply control ``u`` (m,): ``(next state (n,), reward, terminated, truncated, observation (K,))``."""
        obs, reward, terminated, truncated, _ = self.env.step(self.action(u))
        return self.observation_map(obs), float(reward), bool(terminated), bool(truncated), np.asarray(obs, np.float64)

    def close(self) -> None:
        """Close the environment."""
        self.env.close()
