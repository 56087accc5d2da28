"""The figures of a gymnasium plant's run and compare, and ``compare --from`` with episodes (issue 27).

Kinds (docs/testing.md): properties read back from the figures' artists against the result files (the
histogram's counts are a hand count of episodes.csv's returns in the drawn bins and sum to each method's
episodes; the published lines sit at rl_reference.yaml's means; each episode line is that episode's rows of
trajectory.csv); a model-plant run draws no episode figure; and ``compare --from`` carries every episode row
of its source (row count and returns equal), refusing an episodes.csv that is not its trajectory's.
Coarse: 3 episodes x 12 steps of gym_pendulum on a 21 x 17 grid.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from matplotlib.lines import Line2D
from matplotlib.patches import StepPatch
from typer.testing import CliRunner

pytest.importorskip("gymnasium")

from vmcdp_cli.cli.app import app  # noqa: E402
from vmcdp_cli.model.systems.base import wrap_angle  # noqa: E402
from vmcdp_cli.plots.episodes import draw_episode_states, draw_returns, return_histograms  # noqa: E402
from vmcdp_cli.plots.problem_facts import read_problem_facts  # noqa: E402
from vmcdp_cli.plots.run import plot_directory  # noqa: E402

from .conftest import CONFIGS, ROOT, load_yaml  # noqa: E402
from .test_plots import _planar_point_mass, _refuse_to_build, _write_run  # noqa: E402

runner = CliRunner()
EPISODES, STEPS = 3, 12
FIGURES = {"episodes_states.png", "episodes_controls.png", "episodes_returns.png"}


def _pendulum(methods) -> dict:
    data = load_yaml("gym_pendulum.yaml")
    data["simulation"]["target_tol"] = 10.0  # the plant machinery, not the outcome: every end state counts
    data["plant"].update(episodes=EPISODES, seed=3, max_episode_steps=STEPS)
    data["methods"] = list(methods)
    data["grid"]["nodes"] = [21, 17]
    data["action_grid"]["nodes"] = 9
    return data


@pytest.fixture(scope="module")
def gym_dirs(tmp_path_factory):
    """A run of LQR, and a compare of LQR (``--from`` the run) with ID-VMC-VI (run by the compare)."""
    folder = tmp_path_factory.mktemp("gym")
    cfg = folder / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(_pendulum(["lqr", "id-vmc-vi"])))
    run = folder / "run"
    result = runner.invoke(app, ["run", str(cfg), "--method", "lqr", "--out", str(run)])
    assert result.exit_code == 0, result.output
    cmp = folder / "cmp"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "lqr,id-vmc-vi", "--from", str(run), "--out", str(cmp)])
    assert result.exit_code == 0, result.output
    return cfg, run, cmp


def _facts(folder):
    return read_problem_facts(json.loads((folder / "manifest.json").read_text()), folder / "manifest.json")


@pytest.mark.parametrize("which", ["run", "compare"])
def test_a_gym_directory_gets_the_episode_figures_without_building_anything(which, gym_dirs, monkeypatch):
    _, run, cmp = gym_dirs
    folder = run if which == "run" else cmp
    monkeypatch.chdir(ROOT)  # rl_reference.yaml is read from ./configs
    _refuse_to_build(monkeypatch)
    written = {p.name: p for p in plot_directory(folder)}
    assert FIGURES <= set(written), sorted(written)
    assert {"fig1_states.png", "fig2_controls.png"} <= set(written)
    assert all(written[name].stat().st_size > 2000 for name in FIGURES)
    result = runner.invoke(app, ["plot", str(folder), "--episodes", "2"])
    assert result.exit_code == 0 and "episodes_returns.png" in result.output, result.output


def test_the_histogram_counts_every_episode_once_and_shows_the_published_means(gym_dirs, monkeypatch):
    """Read back from the figure: each panel's StepPatch counts equal a hand count of that method's returns in
    the drawn bins and sum to its episodes (3 each); the vertical lines sit at rl_reference.yaml's means."""
    _, _, cmp = gym_dirs
    episodes = pd.read_csv(cmp / "episodes.csv")
    reference = yaml.safe_load((CONFIGS / "rl_reference.yaml").read_text())["environments"]["Pendulum-v1"]
    fig = draw_returns(episodes, "Pendulum-v1", reference)
    panels = [ax for ax in fig.axes if any(isinstance(a, StepPatch) for a in ax.get_children())]
    assert len(panels) == 2  # one per method
    for ax in panels:
        (patch,) = [a for a in ax.get_children() if isinstance(a, StepPatch)]
        method = "id-vmc-vi" if patch.get_label().startswith("ID-VMC-VI") else "lqr"
        counts, edges = patch.get_data().values, patch.get_data().edges
        returns = episodes.loc[episodes["method"] == method, "return"].to_numpy()
        hand = [int(np.sum((returns >= lo) & ((returns < hi) | ((hi == edges[-1]) & (returns <= hi)))))
                for lo, hi in zip(edges[:-1], edges[1:])]  # numpy's bins: the last one closed
        assert counts.tolist() == hand and counts.sum() == EPISODES == len(returns)
        lines = sorted(float(line.get_xdata()[0]) for line in ax.get_lines() if isinstance(line, Line2D))
        expected = sorted([e["mean"] for e in reference["agents"].values()] + [float(returns.mean())])
        np.testing.assert_allclose(lines, expected, rtol=0, atol=1e-12)
    edges, counts = return_histograms(episodes)
    assert {m: int(c.sum()) for m, c in counts.items()} == {"id-vmc-vi": EPISODES, "lqr": EPISODES}


def test_the_bins_are_shared_and_a_stopped_episode_is_left_out():
    """Methods whose returns do not overlap each keep every episode on the shared bins (which span all the
    returns); a stopped episode's return is partial and is left out (summary.csv leaves it out of return_mean)."""
    episodes = pd.DataFrame({"method": ["lqr"] * 3 + ["vi"] * 4, "episode": [0, 1, 2, 0, 1, 2, 3],
                             "return": [-100.0, -120.0, -5.0, -300.0, -250.0, -260.0, -280.0],
                             "ended": ["truncated", "truncated", "stopped"] + ["truncated"] * 4})  # fmt: skip
    edges, counts = return_histograms(episodes, bins=8)  # edges every 25 from -300; the last bin is closed
    assert edges[0] == -300.0 and edges[-1] == -100.0 and len(edges) == 9
    assert counts["lqr"].sum() == 2 and counts["vi"].sum() == 4
    assert counts["lqr"].tolist() == [0, 0, 0, 0, 0, 0, 0, 2] and counts["vi"].tolist() == [2, 1, 1, 0, 0, 0, 0, 0]


def test_each_episode_line_is_that_episodes_rows(gym_dirs):
    """episodes_states: per method, one line per episode (the first 2 asked), each the episode's rows of
    trajectory.csv against the time since its reset (the angle wrapped near its command 0)."""
    _, _, cmp = gym_dirs
    data = pd.read_csv(cmp / "trajectory.csv")
    fig = draw_episode_states(data, _facts(cmp), count=2)
    axes = np.array(fig.axes).reshape(2, 2)  # rows th, w; columns ID-VMC-VI, LQR (the figures' order)
    for c, method in enumerate(["id-vmc-vi", "lqr"]):
        assert axes[0, c].get_title() == {"lqr": "LQR", "id-vmc-vi": "ID-VMC-VI"}[method]
        for r, column in enumerate(["x0", "x1"]):
            lines = axes[r, c].get_lines()
            assert len(lines) == 2
            for episode, line in enumerate(lines):
                rows = data[(data["method"] == method) & (data["episode"] == episode)]
                y = np.asarray(line.get_ydata(), dtype=float)
                want = wrap_angle(rows[column].to_numpy()) if column == "x0" else rows[column].to_numpy()
                np.testing.assert_allclose(y[np.isfinite(y)], want, rtol=0, atol=1e-12)
                np.testing.assert_allclose(np.asarray(line.get_xdata())[np.isfinite(y)], np.arange(STEPS) * 0.05,
                                           atol=1e-12)  # fmt: skip


def test_a_model_plant_run_draws_no_episode_figure(tmp_path):
    run = tmp_path / "run"
    _write_run(run, _planar_point_mass())
    names = {p.name for p in plot_directory(run)}
    assert names and not any(n.startswith("episodes_") for n in names)
    result = runner.invoke(app, ["plot", str(run), "--episodes", "2"])
    assert result.exit_code == 2 and "--episodes: applies to runs on a gymnasium plant only" in result.output


def test_compare_from_a_gym_run_carries_every_episode(gym_dirs):
    """The compare's episodes.csv holds the source's LQR rows unchanged (3 rows, the same returns) and the
    episodes of the method it ran (those of its runs/ folder)."""
    _, run, cmp = gym_dirs
    source = pd.read_csv(run / "episodes.csv")
    merged = pd.read_csv(cmp / "episodes.csv")
    lqr = merged[merged["method"] == "lqr"].reset_index(drop=True)
    assert len(lqr) == len(source) == EPISODES
    pd.testing.assert_frame_equal(lqr, source)
    (fresh,) = (cmp / "runs").iterdir()
    ran = pd.read_csv(fresh / "episodes.csv")
    pd.testing.assert_frame_equal(merged[merged["method"] == "id-vmc-vi"].reset_index(drop=True), ran)
    trajectory = pd.read_csv(cmp / "trajectory.csv")
    sums = trajectory.groupby(["method", "episode"], sort=False)["reward"].sum()
    np.testing.assert_allclose(merged.set_index(["method", "episode"]).loc[sums.index, "return"], sums, rtol=1e-12)


def test_compare_refuses_a_source_whose_episodes_are_not_its_trajectorys(gym_dirs, tmp_path):
    import shutil

    cfg, run, _ = gym_dirs
    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    episodes = pd.read_csv(bad / "episodes.csv")
    episodes.loc[1, "return"] += 1.0
    episodes.to_csv(bad / "episodes.csv", index=False)
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "lqr", "--from", str(bad), "--out", str(tmp_path / "c")])
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert "episodes.csv" in text and "episode 1 of lqr has return" in text and "Traceback" not in text
    (bad / "episodes.csv").unlink()
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "lqr", "--from", str(bad), "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "holds no episodes.csv" in " ".join(result.output.split()), result.output
