"""Published reinforcement-learning returns beside vmcdp's, for a run on a gymnasium plant (issue 27).

``configs/rl_reference.yaml`` holds, per environment id, the mean and standard deviation of the return
each published agent reached, and where the numbers come from; the values live in that file, never in
code, and are read by :func:`vmcdp_cli.spec.rl_reference.load_rl_reference` (re-exported here).
:func:`plant_table` lays out vmcdp's mean return over its seeded episodes (from ``summary.csv``:
``return_mean``, ``return_std``, ``episodes``, ``solved_episodes``) with its median planning time per step,
then the published entries, as the second table of a compare's ``table.md``.
"""

from __future__ import annotations

import pandas as pd

from vmcdp_cli.formatting import human_seconds
from vmcdp_cli.methods import METHOD_LABELS
from vmcdp_cli.spec.rl_reference import RL_REFERENCE_FILE, RLEntry, RLEnvironment, load_rl_reference  # noqa: F401


def _return_text(mean: float, std: float) -> str:
    return f"{mean:.1f} ± {std:.1f}"


def plant_table(summary: pd.DataFrame, env_id: str, reference: dict | None) -> list[str]:
    """The markdown lines of the returns table: vmcdp's methods, then the published agents.

    Parameters
    ----------
    summary : DataFrame
        The compare's summary rows (one per method, with the plant summary columns).
    env_id : str
        The environment id.
    reference : dict or None
        :func:`load_rl_reference`'s entry.
    """
    lines = [f"## {env_id}: return per episode (mean ± std)", "",
             "| Method | Source | Return | Episodes | Mean length (steps) | Solved | Median CPU time per step |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for _, r in summary.iterrows():
        label = METHOD_LABELS.get(str(r["method"]), str(r["method"]))
        mean, std = float(r.get("return_mean", float("nan"))), float(r.get("return_std", float("nan")))
        episodes = r.get("episodes", float("nan"))
        length = r.get("length_mean", float("nan"))
        solved = r.get("solved_episodes", float("nan"))
        solved_text = "—" if pd.isna(solved) else f"{int(solved)} of {int(episodes)}"
        lines.append(f"| {label} | vmcdp | {_return_text(mean, std) if mean == mean else '—'} | "
                     f"{'—' if pd.isna(episodes) else int(episodes)} | {'—' if pd.isna(length) else f'{length:.4g}'} | "
                     f"{solved_text} | "
                     f"{human_seconds(float(r['plan_s_median']))} |")  # fmt: skip
    notes = ["", "- vmcdp: the return is the environment's own reward summed over each seeded episode (episode i "
             "resets with plant.seed + i); the std is over those episodes (ddof = 0); per-episode rows in "
             "episodes.csv. Returns compare with the published ones only over episodes of the environment's "
             "own length (not shortened with plant.max_episode_steps or simulation.horizon)."]  # fmt: skip
    if reference is None:
        notes.append(f"- No published returns for {env_id} in {RL_REFERENCE_FILE}.")
        return lines + notes
    for agent, entry in reference["agents"].items():
        lines.append(f"| {agent} | published | {_return_text(entry['mean'], entry['std'])} | — | — | — | — |")
    notes.append(f"- Published: {reference['source']}" + (f" {reference['note']}" if reference.get("note") else ""))
    return lines + notes
