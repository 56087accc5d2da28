"""``plant.trajectory_episodes``: trajectory.csv keeps the first N episodes, nothing else changes (issue 27).

A study of 100 episodes x 999 steps writes ~250 MB of per-step rows; the committed gym results keep the
rows of the episodes their figures draw. Kinds (docs/testing.md): agreement between two runs of the same
seeded episodes, one with the limit (episodes.csv and summary.csv equal, trajectory.csv the other's first
rows), and ``compare --from`` of a limited run carrying every episode and still refusing an episodes.csv
whose recorded returns are not the trajectory's. Coarse: 4 episodes x 6 steps of gym_pendulum, LQR.
"""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

pytest.importorskip("gymnasium")

from vmcdp_cli.cli.app import app  # noqa: E402

from .conftest import load_yaml  # noqa: E402

runner = CliRunner()
EPISODES, KEPT = 4, 2


def _config(folder, limit) -> str:
    data = load_yaml("gym_pendulum.yaml")
    data["simulation"]["target_tol"] = 10.0  # the plant machinery, not the outcome: every end state counts
    data["plant"].update(episodes=EPISODES, seed=5, max_episode_steps=6)
    data["plant"]["trajectory_episodes"] = limit  # None: every episode (the shipped config keeps 3)
    data["methods"] = ["lqr"]
    path = folder / f"cfg_{limit}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("traj")
    out = {}
    for limit in (None, KEPT):
        out[limit] = folder / f"run_{limit}"
        result = runner.invoke(app, ["run", _config(folder, limit), "--out", str(out[limit])])
        assert result.exit_code == 0, result.output
    return folder, out


def test_the_limit_keeps_the_first_episodes_rows_and_changes_no_total(runs):
    _, out = runs
    full, kept = (pd.read_csv(out[k] / "trajectory.csv") for k in (None, KEPT))
    assert sorted(full["episode"].unique()) == list(range(EPISODES))
    assert sorted(kept["episode"].unique()) == list(range(KEPT))
    pd.testing.assert_frame_equal(kept.drop(columns="plan_s"), full[full["episode"] < KEPT].drop(columns="plan_s"))
    for name in ("episodes.csv", "summary.csv"):
        a, b = (pd.read_csv(out[k] / name) for k in (None, KEPT))
        timing = [c for c in a.columns if c.startswith("plan_s") or c.endswith("_bytes") or c == "memory_peak"]
        pd.testing.assert_frame_equal(a.drop(columns=timing), b.drop(columns=timing))
    assert len(pd.read_csv(out[KEPT] / "episodes.csv")) == EPISODES


def test_compare_from_a_limited_run_carries_every_episode_and_checks_the_recorded_ones(runs):
    folder, out = runs
    cfg = _config(folder, KEPT)
    cmp = folder / "cmp"
    result = runner.invoke(app, ["compare", cfg, "--methods", "lqr", "--from", str(out[KEPT]), "--out", str(cmp)])
    assert result.exit_code == 0, result.output
    pd.testing.assert_frame_equal(pd.read_csv(cmp / "episodes.csv"), pd.read_csv(out[KEPT] / "episodes.csv"))
    bad = folder / "bad"
    shutil.copytree(out[KEPT], bad)
    episodes = pd.read_csv(bad / "episodes.csv")
    episodes.loc[1, "return"] += 1.0  # a recorded episode
    episodes.to_csv(bad / "episodes.csv", index=False)
    result = runner.invoke(app, ["compare", cfg, "--methods", "lqr", "--from", str(bad), "--out", str(folder / "c2")])
    assert result.exit_code == 2 and "episode 1 of lqr has return" in " ".join(result.output.split()), result.output
    trajectory = pd.read_csv(bad / "trajectory.csv")
    episodes.loc[1, "return"] -= 1.0
    episodes.to_csv(bad / "episodes.csv", index=False)
    trajectory[trajectory["episode"] == 0].to_csv(bad / "trajectory.csv", index=False)  # a recorded episode gone
    result = runner.invoke(app, ["compare", cfg, "--methods", "lqr", "--from", str(bad), "--out", str(folder / "c3")])
    assert result.exit_code == 2 and "the files come from different runs" in " ".join(result.output.split()), result.output


def test_the_limit_must_be_positive(tmp_path):
    data = load_yaml("gym_pendulum.yaml")
    data["simulation"]["target_tol"] = 10.0  # the plant machinery, not the outcome: every end state counts
    data["plant"]["trajectory_episodes"] = 0
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["validate", str(path), "--no-preflight"])
    assert result.exit_code == 2 and "plant.trajectory_episodes" in result.output, result.output
