"""The status of a run on a plant whose environment has no reward threshold (Pendulum-v1), issue 24's rule per episode.

Kinds (docs/testing.md): a brute-force reference written in the test (the recorded controls replayed on a
fresh Pendulum-v1 give each episode's last state; the episodes whose last state is farther than
``simulation.target_tol`` from the command are counted by hand) and properties of the rule (a fallback
majority, an episode ending off the command, and neither). A run ending ``not_reached`` exits 1 with what was
recorded on disk. Coarse: 3 episodes x 12 steps of gym_pendulum.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

gym = pytest.importorskip("gymnasium")

from vmcdp_cli.cli.app import app  # noqa: E402
from vmcdp_cli.experiment.episodes import unthresholded_outcome  # noqa: E402
from vmcdp_cli.experiment.simulate import MethodSummary  # noqa: E402

from .conftest import load_yaml  # noqa: E402

runner = CliRunner()
EPISODES, STEPS, SEED = 3, 12, 3


def _wrapped(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_episodes_ending_off_the_command_make_the_run_not_reached(tmp_path):
    data = load_yaml("gym_pendulum.yaml")
    data["plant"].update(episodes=EPISODES, seed=SEED, max_episode_steps=STEPS)
    data["methods"] = ["lqr"]
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(cfg), "--out", str(out)])
    trajectory = pd.read_csv(out / "trajectory.csv")
    tol = data["simulation"]["target_tol"]
    off = []
    for episode in range(EPISODES):  # the last state of each episode, by replaying its controls by hand
        env = gym.make("Pendulum-v1", max_episode_steps=STEPS)
        obs, _ = env.reset(seed=SEED + episode)
        for u in trajectory[trajectory["episode"] == episode]["u0"]:
            obs, *_ = env.step(np.array([u], dtype=np.float32))
        env.close()
        th, w = math.atan2(obs[1], obs[0]), float(obs[2])
        if math.hypot(_wrapped(th), w) > tol:  # the command is upright at rest; both states are tracked
            off.append(episode)
    summary = pd.read_csv(out / "summary.csv").iloc[0]
    assert off, "12 steps from a random reset should leave some episode off upright"
    assert summary["status"] == "not_reached" and not summary["reached"]
    assert result.exit_code == 1, result.output
    assert f"{len(off)} of {EPISODES} episodes ended farther than simulation.target_tol = {tol:g}" in " ".join(
        result.output.split())
    assert len(pd.read_csv(out / "episodes.csv")) == EPISODES  # nothing recorded is lost


def _summary(steps: int, fallback: int) -> MethodSummary:
    s = MethodSummary(method="m")
    s.steps, s.fallback_steps = steps, fallback
    return s


def test_the_rule_fallback_majority_then_episodes_off_then_complete():
    assert unthresholded_outcome(_summary(100, 51), [], 5, 0.05)[0] == "not_reached"  # most steps on the fallback
    assert "51 of 100 steps used a fallback" in unthresholded_outcome(_summary(100, 51), [2], 5, 0.05)[1]
    assert unthresholded_outcome(_summary(100, 50), [], 5, 0.05) == ("complete", "")  # half is not a majority
    status, reason = unthresholded_outcome(_summary(100, 0), [1, 4], 5, 0.05)
    assert status == "not_reached" and reason.startswith("2 of 5 episodes ended farther") and "(episodes 1, 4)" in reason
