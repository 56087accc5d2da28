"""gymnasium environments as the plant (issue 27 section 1).

Kinds (docs/testing.md): a brute-force reference written in the test (the same environment stepped by hand
with the recorded controls gives the same states and rewards; Pendulum-v1's physics written out from its
source); properties (the maps, seeds that reproduce and shift, episodes.csv sums the rows); agreement (a
``plant: {kind: model}`` run equals a run without a plant section); and the bad-input catalogue (exit 2 with
the field path; a state off the grid exits 1 and keeps what was recorded).
"""

from __future__ import annotations

import copy
import math
import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

gym = pytest.importorskip("gymnasium")

import vmcdp_cli as vm  # noqa: E402
from vmcdp_cli.cli.app import app  # noqa: E402
from vmcdp_cli.errors import ConfigError  # noqa: E402
from vmcdp_cli.model.plant import ExpressionMap  # noqa: E402
from vmcdp_cli.spec.build import build_scenario  # noqa: E402
from vmcdp_cli.spec.load import parse_config, scenario_from_mapping  # noqa: E402

from .conftest import CONFIGS, load_yaml  # noqa: E402

runner = CliRunner()


def _pendulum(episodes=2, steps=6, seed=3, methods=("lqr",)) -> dict:
    data = load_yaml("gym_pendulum.yaml")
    data["simulation"]["target_tol"] = 10.0  # the plant machinery, not the outcome: every end state counts
    data["plant"].update(episodes=episodes, seed=seed, max_episode_steps=steps)
    data["methods"] = list(methods)
    data["grid"]["nodes"] = [21, 17]
    data["action_grid"]["nodes"] = 9
    return data


def _scenario(data):
    return scenario_from_mapping(copy.deepcopy(data))


def test_the_loop_sees_what_a_hand_stepped_environment_gives():
    """The recorded controls, applied by hand to a fresh Pendulum-v1 reset with seed + i, give the same
    observations (hence states) and rewards, step by step; and the states follow Pendulum-v1's physics as its
    source writes it (pendulum.py ``step``: newthdot = thdot + (3 g / (2 l) sin th + 3 / (m l^2) u) dt, clipped
    to 8; newth = th + newthdot dt; reward -(th^2 + 0.1 thdot^2 + 0.001 u^2)), to float32 rounding."""
    data = _pendulum(episodes=2, steps=6, seed=3)
    result = vm.simulate(_scenario(data), "lqr")
    assert result.status == "complete", result.reason
    rows = result.trajectory
    assert len(rows) == 12 and rows["step"].tolist() == list(range(12))
    for episode in (0, 1):
        ep = rows[rows["episode"] == episode]
        assert ep["episode_step"].tolist() == list(range(6))
        env = gym.make("Pendulum-v1", max_episode_steps=6)
        obs, _ = env.reset(seed=3 + episode)
        for _, r in ep.iterrows():
            np.testing.assert_allclose([r["x0"], r["x1"]], [math.atan2(obs[1], obs[0]), obs[2]], rtol=0, atol=1e-12)
            th, w, u = r["x0"], r["x1"], float(np.float32(r["u0"]))
            obs, reward, terminated, truncated, _ = env.step(np.array([r["u0"]], dtype=np.float32))
            assert r["reward"] == pytest.approx(reward, abs=1e-12)
            assert bool(r["terminated"]) == terminated and bool(r["truncated"]) == truncated
            # the physics by hand, on the observed (float32-rounded) state
            assert reward == pytest.approx(-(th**2 + 0.1 * w**2 + 0.001 * u**2), abs=1e-5)
            w_new = np.clip(w + (15.0 * np.sin(th) + 3.0 * u) * 0.05, -8, 8)
            th_new = th + w_new * 0.05
            np.testing.assert_allclose([np.cos(th_new), np.sin(th_new), w_new], obs, atol=1e-5)
        assert truncated and not terminated  # the time limit of 6 steps ends each episode
        env.close()
    # vmcdp's own stage cost is -T x the reward of the same step (the config's cost is the reward's, x T)
    np.testing.assert_allclose(rows["stage_cost"], -0.05 * rows["reward"], rtol=1e-5, atol=1e-7)


def test_seeds_reproduce_and_episode_i_is_seed_plus_i():
    """Two runs with one seed are identical; with seed + 1 the first episode is the other's second."""
    a = vm.simulate(_scenario(_pendulum(seed=10)), "lqr").trajectory
    b = vm.simulate(_scenario(_pendulum(seed=10)), "lqr").trajectory
    c = vm.simulate(_scenario(_pendulum(seed=11)), "lqr").trajectory
    cols = ["x0", "x1", "u0", "reward"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    np.testing.assert_array_equal(c[c["episode"] == 0][cols].to_numpy(), a[a["episode"] == 1][cols].to_numpy())
    assert not np.allclose(a[a["episode"] == 0]["x0"], a[a["episode"] == 1]["x0"])


def test_the_maps():
    """atan2 recovers the angle from its cosine and sine in (-pi, pi]; an action map scales; constants resolve."""
    angle = ExpressionMap(["atan2(obs1, obs0)", "obs2"], ["obs0", "obs1", "obs2"], "plant.observation")
    for th in (-3.0, -0.5, 0.0, 2.0, 3.1):
        np.testing.assert_allclose(angle([np.cos(th), np.sin(th), 0.25]), [th, 0.25], atol=1e-15)
    act = ExpressionMap(["k * u", "u - 1"], ["u"], "plant.action", {"k": 2.0})
    np.testing.assert_allclose(act([0.75]), [1.5, -0.25])
    with pytest.raises(ConfigError, match=r"plant.observation.0: unknown name 'obs3'"):
        ExpressionMap(["obs3"], ["obs0", "obs1", "obs2"], "plant.observation")
    # the default action map is the controls in order; an explicit one reaches the environment
    data = _pendulum(episodes=1, steps=3)
    data["plant"]["action"] = ["0.5 * u"]
    halved = vm.simulate(_scenario(data), "lqr").trajectory
    env = gym.make("Pendulum-v1", max_episode_steps=3)
    obs, _ = env.reset(seed=3)
    obs, reward, *_ = env.step(np.array([0.5 * halved["u0"].iloc[0]], dtype=np.float32))
    assert halved["reward"].iloc[0] == pytest.approx(reward, abs=1e-12)
    assert halved["x0"].iloc[1] == pytest.approx(math.atan2(obs[1], obs[0]), abs=1e-12)


def test_a_model_plant_section_changes_nothing():
    """``plant: {kind: model}`` is the default: the same closed loop and config as no plant section."""
    base = load_yaml("double_integrator.yaml") | {"methods": ["id-vmc-vi"]}
    base["simulation"]["horizon"] = 1.0
    with_plant = copy.deepcopy(base) | {"plant": {"kind": "model"}}
    runs = [vm.simulate(build_scenario(parse_config(d)), "id-vmc-vi") for d in (base, with_plant)]
    cols = [c for c in runs[0].trajectory.columns if c != "plan_s"]
    pd.testing.assert_frame_equal(runs[0].trajectory[cols], runs[1].trajectory[cols])
    assert runs[0].scenario.config == runs[1].scenario.config and runs[0].scenario.plant is None
    assert runs[0].summary["performance_index"] == runs[1].summary["performance_index"]


def test_run_and_compare_write_episodes_and_the_published_returns(write_config, tmp_path):
    """``vmcdp run`` writes episodes.csv (return = the rows' rewards summed, length, seed, solved) and the plant's
    summary columns; ``vmcdp compare`` shows the mean return beside rl_reference.yaml's entries."""
    cfg = write_config(_pendulum(episodes=3, steps=4, methods=("lqr", "id-vmc-vi")))
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(cfg), "--out", str(out)])
    statuses = pd.read_csv(out / "summary.csv")["status"].tolist()
    assert result.exit_code == (0 if statuses == ["complete"] * 2 else 1), (statuses, result.output)
    episodes = pd.read_csv(out / "episodes.csv")
    trajectory = pd.read_csv(out / "trajectory.csv")
    assert episodes["method"].tolist() == ["lqr"] * 3 + ["id-vmc-vi"] * 3
    for _, e in episodes.iterrows():
        rows = trajectory[(trajectory["method"] == e["method"]) & (trajectory["episode"] == e["episode"])]
        assert e["return"] == pytest.approx(rows["reward"].sum(), abs=1e-9)
        assert e["length"] == len(rows) == 4 and e["ended"] == "truncated" and e["seed"] == 3 + e["episode"]
        assert e["plan_s_median"] == pytest.approx(rows["plan_s"].median())
    assert episodes["solved"].isna().all()  # Pendulum-v1 has no reward_threshold
    summary = pd.read_csv(out / "summary.csv").set_index("method")
    for m in ("lqr", "id-vmc-vi"):
        returns = episodes[episodes["method"] == m]["return"]
        assert summary.loc[m, "return_mean"] == pytest.approx(returns.mean())
        assert summary.loc[m, "return_std"] == pytest.approx(returns.std(ddof=0))
        assert summary.loc[m, "episodes"] == 3 and summary.loc[m, "length_mean"] == 4
    plotted = runner.invoke(app, ["plot", str(out)])  # the time figures draw each method's first episode
    assert plotted.exit_code == 0 and (out / "plots" / "fig1_states.png").is_file(), plotted.output
    (tmp_path / "rl_reference.yaml").write_text((CONFIGS / "rl_reference.yaml").read_text())
    cmp_out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "lqr", "--out", str(cmp_out)])
    assert result.exit_code == 0, result.output
    md = (cmp_out / "table.md").read_text()
    assert "## Pendulum-v1: return per episode (mean ± std)" in md
    assert "| TQC | published | -151.3 ± 87.9 |" in md
    mean, std = summary.loc["lqr", "return_mean"], summary.loc["lqr", "return_std"]
    assert f"| LQR | vmcdp | {mean:.1f} ± {std:.1f} | 3 | 4 | — |" in md


def test_mountain_car_is_solved_at_the_registered_threshold(write_config, tmp_path):
    """MountainCarContinuous-v0 registers reward_threshold 90: an episode cut short by a time limit of 5 steps
    is not solved, the method ends not_reached (exit 1), and what was recorded is on disk."""
    data = load_yaml("gym_mountain_car.yaml")
    data["plant"].update(episodes=2, max_episode_steps=5)
    data["methods"] = ["lqr"]
    out = tmp_path / "mc"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "2 of 2 episodes were not solved (return below 90)" in " ".join(result.output.split())
    episodes = pd.read_csv(out / "episodes.csv")
    assert episodes["solved"].tolist() == [False, False] and episodes["length"].tolist() == [5, 5]
    summary = pd.read_csv(out / "summary.csv")
    assert summary["status"].tolist() == ["not_reached"] and summary["reward_threshold"].tolist() == [90.0]


def test_mountain_cars_model_is_the_environments_step():
    """The semi-implicit model with T = 1 is continuous_mountain_car.py's step away from its clips: set the
    environment's state, step it, compare."""
    data = load_yaml("gym_mountain_car.yaml")
    system = _scenario(data).problem.system
    env = gym.make("MountainCarContinuous-v0")
    env.reset(seed=0)
    for p, v, u in [(-0.5, 0.0, 1.0), (-0.9, 0.03, -0.4), (0.1, -0.02, 0.7)]:
        env.unwrapped.state = np.array([p, v], dtype=np.float64)
        obs, *_ = env.step(np.array([u], dtype=np.float32))
        x_next = system.step(np.array([[p, v]]), np.array([[u]]), np.zeros(0))[0]
        np.testing.assert_allclose(x_next, obs, atol=1e-7)  # the environment returns float32
    env.close()


BAD = {
    "unknown environment id": (lambda d: d["plant"].update(id="Pendulum-v9"), "plant.id: unknown gymnasium "
                               "environment 'Pendulum-v9'; did you mean Pendulum-v1"),
    "observation map of the wrong length": (lambda d: d["plant"].update(observation=["obs0"]),
                                            "plant.observation: needs one expression per state (2: th, w), got 1"),
    "observation map outside the observation": (lambda d: d["plant"].update(observation=["obs0", "obs3"]),
                                                "plant.observation.1: unknown name 'obs3'"),
    "action map of the wrong length": (lambda d: d["plant"].update(action=["u", "u"]),
                                       "plant.action: the environment takes 1 action entries; the action map gives 2"),
    "make_kwargs the environment refuses": (lambda d: d["plant"].update(make_kwargs={"gravity": 9.81}),
                                            "plant.make_kwargs: gymnasium.make('Pendulum-v1') refused them"),
    "a time step other than the environment's": (lambda d: d["simulation"].update(dt=0.1),
                                                 "simulation.dt: is 0.1 s but Pendulum-v1 steps 0.05 s"),
    "an unknown plant field": (lambda d: d["plant"].update(episode=3), "plant.episode: unknown field"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_plant_input_exits_2_naming_the_field(case, write_config, tmp_path):
    change, expected = BAD[case]
    data = _pendulum()
    change(data)
    out = tmp_path / "never"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert expected in " ".join(result.output.split()), result.output
    assert "Traceback" not in result.output and not out.exists()


def test_gymnasium_missing_exits_2_with_the_install_command(write_config, monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # import gymnasium now raises ImportError
    result = runner.invoke(app, ["validate", "--no-preflight", str(write_config(_pendulum()))])
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert "plant.kind: a gymnasium plant needs the gymnasium package" in text and "pip install 'vmcdp[gym]'" in text


def test_an_observation_off_the_grid_stops_with_the_state_named_and_keeps_the_rows(write_config, tmp_path):
    """A grid of |w| <= 0.5 (the reset draws |w| <= 1) under id-vi: exit 1 naming episode, step and state;
    the rows and episodes so far are on disk."""
    data = _pendulum(episodes=4, steps=5, seed=0, methods=("id-vi",))
    data["grid"].update(lower=[-math.pi, -0.5], upper=[math.pi, 0.5], nodes=[21, 11])
    out = tmp_path / "off"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 1, result.output
    text = " ".join(result.output.split())
    assert "lies outside the grid" in text and "widen grid or check plant.observation" in text and "episode " in text
    trajectory = pd.read_csv(out / "trajectory.csv")
    episodes = pd.read_csv(out / "episodes.csv")
    assert len(trajectory) == episodes["length"].sum() > 0 and episodes["ended"].iloc[-1] == "stopped"
    assert pd.read_csv(out / "summary.csv")["status"].tolist() == ["failed"]


@pytest.mark.parametrize("name", ["gym_pendulum.yaml", "gym_mountain_car.yaml"])
def test_shipped_gym_configs_validate(name):
    result = runner.invoke(app, ["validate", str(CONFIGS / name), "--no-preflight"])
    assert result.exit_code == 0, result.output
