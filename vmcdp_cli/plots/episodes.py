"""Figures of a run or compare directory on a gymnasium plant (issue 27): episodes and their returns.

Drawn from result files only, like the rest of :mod:`vmcdp_cli.plots`: ``trajectory.csv`` (with its
``episode`` and ``episode_step`` columns), ``episodes.csv`` (one row per method and episode), ``config.yaml``
(``plant.id``, read as data) and the published returns of ``rl_reference.yaml``
(:func:`vmcdp_cli.spec.rl_reference.load_rl_reference`: beside the directory's ``config.yaml``, then in
``./configs``). Figures, in ``DIR/plots/``:

* ``episodes_states``: each state against the time since the episode's reset, one panel per state and
  method, one line per episode (the first ``episodes`` of each method, default 3), angles wrapped as in
  ``fig1_states``;
* ``episodes_controls``: each control the same way, held over its step, with the control box in red;
* ``episodes_returns``: a histogram of the episode returns per method (one panel each, on shared bins),
  with the published mean returns of the environment as vertical lines when ``rl_reference.yaml`` has it.
  Episodes a failure cut short (``ended`` = ``stopped``: a partial return) are left out, as ``summary.csv``
  leaves them out of ``return_mean``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from vmcdp_cli.errors import ConfigError  # noqa: E402
from vmcdp_cli.plots.lines import held, save_figure, wrapped_angle_line  # noqa: E402
from vmcdp_cli.plots.problem_facts import ProblemFacts  # noqa: E402
from vmcdp_cli.plots.style import METHOD_LABEL, METHOD_ORDER  # noqa: E402

#: Episodes drawn per method in the time figures unless ``vmcdp plot --episodes`` says otherwise.
DEFAULT_EPISODES = 3
#: The columns of trajectory.csv that mark a run on a gymnasium plant.
EPISODE_TRAJECTORY_COLUMNS = ["episode", "episode_step", "reward"]
#: The columns of episodes.csv the histogram reads.
EPISODE_FILE_COLUMNS = ["method", "episode", "return", "ended"]


def has_episodes(data: pd.DataFrame) -> bool:
    """Whether a trajectory is of a gymnasium plant (it has the ``episode`` column)."""
    return "episode" in data.columns


def _methods(names) -> list[str]:
    present = list(dict.fromkeys(str(m) for m in names))
    return [m for m in METHOD_ORDER if m in present] + [m for m in present if m not in METHOD_ORDER]


def first_episodes(data: pd.DataFrame, count: int) -> dict[str, list[int]]:
    """The first ``count`` episode numbers of each method in the trajectory, in the figures' method order."""
    out = {}
    for m in _methods(data["method"]):
        numbers = sorted(set(data.loc[data["method"] == m, "episode"].astype(int)))
        out[m] = numbers[:count]
    return out


def read_episodes(run_dir: Path) -> pd.DataFrame | None:
    """``episodes.csv`` of a directory, checked (columns, numbers); None when the directory has none.

    Raises
    ------
    ConfigError
        The file lacks a column, has no rows, or a non-finite or non-numeric episode or return.
    """
    from vmcdp_cli.spec.inputs import read_csv_file, require_finite

    path = run_dir / "episodes.csv"
    if not path.is_file():
        return None
    table = read_csv_file(path, EPISODE_FILE_COLUMNS, numeric=["episode", "return"], filled=["method", "episode"])
    if table.empty:
        raise ConfigError.single(str(path), "has no rows")
    require_finite(table, ["episode", "return"], str(path))
    return table


def return_histograms(episodes: pd.DataFrame, bins: int | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Counts of the finished episodes' returns per method, on bins shared by every method.

    Parameters
    ----------
    episodes : DataFrame
        ``episodes.csv`` rows (``method``, ``return``, ``ended``).
    bins : int, optional
        Number of bins; default ``clip(ceil(sqrt(N)), 5, 30)`` for the largest method's ``N`` episodes.

    Returns
    -------
    edges : ndarray, shape (B + 1,)
        Bin edges over all methods' returns (a single value gets a bin of width 1 around it).
    counts : dict of str to ndarray of int, shape (B,)
        Per method (in the figures' order), the number of its episodes in each bin; they sum to its
        episodes that did not end ``stopped``.
    """
    done = episodes[episodes["ended"].astype(str) != "stopped"]
    returns = done["return"].to_numpy(dtype=float)
    methods = [m for m in _methods(episodes["method"]) if (done["method"].astype(str) == m).any()]
    if not len(returns):
        return np.array([0.0, 1.0]), {}
    if bins is None:
        largest = max(int((done["method"].astype(str) == m).sum()) for m in methods)
        bins = int(np.clip(np.ceil(np.sqrt(largest)), 5, 30))
    lo, hi = float(returns.min()), float(returns.max())
    if hi - lo < 1e-12 * max(1.0, abs(lo)):
        lo, hi = lo - 0.5, hi + 0.5
    edges = np.linspace(lo, hi, bins + 1)
    counts = {m: np.histogram(done.loc[done["method"].astype(str) == m, "return"].to_numpy(float), edges)[0]
              for m in methods}  # fmt: skip
    return edges, counts


def draw_returns(episodes: pd.DataFrame, env_id: str | None, reference: dict | None):
    """The histogram figure of :func:`return_histograms`, one panel per method (not saved).

    Each panel is an ``Axes.stairs`` of the method's counts (its StepPatch holds the counts and edges),
    with the method's mean return dashed black and, when ``reference`` is given, each published agent's
    mean return as a vertical line labelled with its name.

    Returns
    -------
    matplotlib.figure.Figure
    """
    edges, counts = return_histograms(episodes)
    methods = list(counts) or ["(none)"]
    fig, axes = plt.subplots(len(methods), 1, figsize=(8, 1.9 * len(methods) + 0.8), sharex=True, squeeze=False)
    agents = list((reference or {}).get("agents", {}).items())
    colors = plt.get_cmap("tab10")
    for ax, m in zip(axes[:, 0], methods):
        if m in counts:
            ax.stairs(counts[m], edges, fill=True, color="tab:blue", alpha=0.6, label=f"{METHOD_LABEL.get(m, m)} "
                      f"({int(counts[m].sum())} episodes)")  # fmt: skip
            done = episodes[(episodes["method"].astype(str) == m) & (episodes["ended"].astype(str) != "stopped")]
            ax.axvline(float(done["return"].mean()), color="k", linestyle="--", linewidth=1.0, label="its mean")
        for i, (agent, entry) in enumerate(agents):  # named in the first panel's legend only
            ax.axvline(float(entry["mean"]), color=colors(i % 10), linewidth=1.0,
                       label=f"{agent} (published mean)" if ax is axes[0, 0] else None)  # fmt: skip
        ax.set_ylabel("episodes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left", ncol=2)
    axes[-1, 0].set_xlabel("return (the environment's reward summed over the episode)")
    where = f"{env_id}: " if env_id else ""
    note = "; published means (rl-baselines3-zoo) as lines" if agents else ""
    fig.suptitle(f"{where}returns per episode{note}", fontsize=10)
    fig.tight_layout()
    return fig


def _episode_panels(data, facts: ProblemFacts, count: int, columns: list[str], labels: list[str], title: str,
                    limits: list[tuple[float, float]] | None = None, held_dt: float | None = None):  # fmt: skip
    """A grid of panels (one row per column drawn, one column per method), one line per episode."""
    chosen = first_episodes(data, count)
    methods = list(chosen)
    fig, axes = plt.subplots(len(columns), len(methods), figsize=(3.2 * len(methods) + 1.0, 2.2 * len(columns) + 0.6),
                             squeeze=False, sharex=True, sharey="row")  # fmt: skip
    colors = plt.get_cmap("tab10")
    for c, m in enumerate(methods):
        rows = data[data["method"] == m]
        for e_i, episode in enumerate(chosen[m]):
            g = rows[rows["episode"].astype(int) == episode].sort_values("episode_step")
            t = g["t"].to_numpy(float)  # the time since the episode's reset (episode_step x dt)
            for r, col in enumerate(columns):
                y = g[col].to_numpy(float)
                style = {"color": colors(e_i % 10), "linewidth": 1.0, "label": f"episode {episode}"}
                if held_dt is not None:
                    tt, yy = held(t, y, held_dt)
                    axes[r, c].plot(tt, yy, drawstyle="steps-post", **style)
                    continue
                index = int(col[1:])
                if index in facts.angle_dims:
                    plan = list(facts.plan_dims)
                    near = g[f"xd{plan.index(index)}"].to_numpy(float) if index in plan else None
                    t_line, y_line = wrapped_angle_line(t, y, near)
                    axes[r, c].plot(t_line, y_line, **style)
                else:
                    axes[r, c].plot(t, y, **style)
        axes[0, c].set_title(METHOD_LABEL.get(m, m), fontsize=9)
        axes[-1, c].set_xlabel("time since reset (s)")
        for r in range(len(columns)):
            if limits is not None:
                for limit in limits[r]:
                    if np.isfinite(limit):
                        axes[r, c].axhline(limit, color="red", linewidth=0.8, linestyle=(0, (4, 2)))
            axes[r, c].grid(alpha=0.3)
    for r, label in enumerate(labels):
        axes[r, 0].set_ylabel(label)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def draw_episode_states(data: pd.DataFrame, facts: ProblemFacts, count: int = DEFAULT_EPISODES):
    """Each state against the time since reset, one line per episode (the first ``count`` of each method)."""
    columns = [f"x{i}" for i in range(facts.n)]
    return _episode_panels(data, facts, count, columns, list(facts.state_names),
                           f"States of the first {count} episodes per method (angles wrapped)")  # fmt: skip


def draw_episode_controls(data: pd.DataFrame, facts: ProblemFacts, dt: float, count: int = DEFAULT_EPISODES):
    """Each control against the time since reset, held over its step, with the control box in red."""
    columns = [f"u{j}" for j in range(facts.m)]
    limits = list(zip(facts.u_lower, facts.u_upper))
    return _episode_panels(data, facts, count, columns, list(facts.control_names),
                           f"Controls of the first {count} episodes per method (held over each step; limits red)",
                           limits=limits, held_dt=dt)  # fmt: skip


def check_episode_columns(data: pd.DataFrame, where: str) -> None:
    """The episode columns of a plant run's trajectory are numbers and finite (vmcdp writes no other)."""
    from vmcdp_cli.spec.inputs import require_finite, require_numeric

    missing = [c for c in EPISODE_TRAJECTORY_COLUMNS if c not in data.columns]
    if missing:
        raise ConfigError.single(where, f"has the episode column but lacks {', '.join(missing)}")
    require_numeric(data, EPISODE_TRAJECTORY_COLUMNS, where)
    require_finite(data, EPISODE_TRAJECTORY_COLUMNS, where)


def plot_episodes(run_dir: Path, data: pd.DataFrame, config: dict, facts: ProblemFacts, out: Path, fmt: str,
                  count: int = DEFAULT_EPISODES, dt: float = 1.0) -> list[Path]:  # fmt: skip
    """Write the episode figures of a plant run (see the module docstring); the paths written.

    Parameters
    ----------
    run_dir : Path
        The run or compare directory (its ``episodes.csv`` and ``config.yaml``).
    data : DataFrame
        Its whole trajectory (every episode).
    config : dict
        Its ``config.yaml``, read as data.
    facts : ProblemFacts
    out : Path
        ``run_dir / "plots"``.
    fmt : str
    count : int
        Episodes per method in the time figures.
    dt : float
        The time step (``simulation.dt``).
    """
    import warnings

    from vmcdp_cli.errors import ConfigWarning
    from vmcdp_cli.spec.rl_reference import load_rl_reference

    written = [save_figure(draw_episode_states(data, facts, count), out, "episodes_states", fmt),
               save_figure(draw_episode_controls(data, facts, dt, count), out, "episodes_controls", fmt)]  # fmt: skip
    episodes = read_episodes(run_dir)
    if episodes is None:
        warnings.warn(f"{run_dir} holds no episodes.csv: no histogram of returns (a compare made before it "
                      "merged its runs' episodes; compare again)", ConfigWarning)  # fmt: skip
        return written
    env_id = ((config.get("plant") or {}).get("id")) or None
    reference = load_rl_reference(run_dir / "config.yaml", str(env_id)) if env_id else None
    written.append(save_figure(draw_returns(episodes, env_id, reference), out, "episodes_returns", fmt))
    return written
