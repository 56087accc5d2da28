"""The four benchmark configs of issue 24 (configs/benchmarks/) and the pre-flight that says, before a run,
where the ID methods cannot work and how long each method takes.

Kinds: each config validates (its physics is cited in its comments); the pre-flight's warning on each
benchmark where the issue's trial saw ID-VMC-VI fail (mostly infeasible or fallback steps), and none on the
shipped pendulum where it works (a control); properties of the time estimate (VI per sweep, per-run bounds,
the one-hour warning); ``validate --set``; each warning printed once; angles plotted wrapped; no paper bars
without a paper reference.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from vmcdp_cli.experiment import preflight as preflight_module
from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import load_config, parse_config
from vmcdp_cli.plots.run import bar_sources, wrapped_angle_line
from vmcdp_cli.experiment.preflight import preflight_method
from vmcdp_cli.experiment.simulate import FALLBACK_MAJORITY

from .conftest import CONFIGS, coarse_uav, load_yaml

runner = CliRunner()
BENCHMARKS = sorted((CONFIGS / "benchmarks").glob("*.yaml"))


def test_the_four_benchmarks_are_there():
    assert [p.stem for p in BENCHMARKS] == ["cartpole", "dubins_disc", "pendulum_swingup", "planar_quadrotor"]


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.stem)
def test_each_benchmark_config_validates(path):
    result = runner.invoke(app, ["validate", str(path), "--no-preflight"])
    assert result.exit_code == 0, result.output
    assert f"{path}: ok" in result.output
    text = path.read_text(encoding="utf-8")
    # the command that regenerates its committed result (a run where compare cannot tabulate failed methods)
    assert ("Regenerate: vmcdp compare" in text or "Regenerate: vmcdp run" in text) and "results/benchmarks/" in text


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.stem)
def test_the_preflight_warns_where_id_vmc_vi_cannot_work(path):
    """ID-VMC-VI on each benchmark (the numpy reference backend: no compilation in the suite): its first nominal
    steps have no feasible candidate, so the pre-flight says it cannot move toward the command."""
    light = ["solver.backend=numpy", "pcp.nodes=11", "solver.lookahead.max_steps=20"]  # kept cheap for the suite
    spec = load_config(str(path), light, methods=["id-vmc-vi"])
    result = preflight_method(build_scenario(spec), "id-vmc-vi")
    assert result.steps >= 1
    assert result.fallback_steps > FALLBACK_MAJORITY * result.steps
    moving = [w for w in result.warnings if "cannot move toward the command" in w]
    assert len(moving) == 1 and "nominal steps had no feasible candidate" in moving[0]


def test_no_preflight_warning_where_the_id_law_works(monkeypatch):
    """The control: configs/pendulum.yaml (held upright from an offset, six-step law), where both ID methods arrive."""
    monkeypatch.setattr(preflight_module, "PREFLIGHT_BUDGET_S", 1e9)  # all ten steps, however slow the machine
    spec = load_config(str(CONFIGS / "pendulum.yaml"), ["solver.backend=numpy"], methods=["id-vmc-vi"])
    scenario = build_scenario(spec)
    result = preflight_method(scenario, "id-vmc-vi")
    assert result.steps == preflight_module.PREFLIGHT_STEPS and result.fallback_steps == 0
    assert result.distance_end < result.distance_start and result.warnings == []
    assert np.isfinite(result.seconds_per_step) and result.seconds_per_step > 0
    assert result.seconds_per_run[0] == pytest.approx(result.seconds_per_step * scenario.steps, rel=1e-12)


def test_vi_is_timed_per_sweep_and_a_long_run_is_warned(monkeypatch):
    scenario = build_scenario(parse_config(coarse_uav(nodes=5, action_nodes=5, horizon=1.0, methods=["vi"])))
    result = preflight_method(scenario, "vi")
    assert result.per_sweep and result.steps == 2
    low, high = result.seconds_per_run
    assert 0 < low < high
    assert high == pytest.approx(low * scenario.problem.settings.max_sweeps, rel=1e-12)
    assert result.warnings == []
    monkeypatch.setattr(preflight_module, "LONG_RUN_S", low / 2)
    warned = preflight_module._warnings(scenario, result)
    assert len(warned) == 1 and "vi is estimated to take at least" in warned[0] and "more than an hour" in warned[0]


def test_validate_takes_set_and_prints_the_preflight(write_config):
    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"]))
    bad = runner.invoke(app, ["validate", str(cfg), "--set", "grid.nodes=1"])
    assert bad.exit_code == 2 and "grid.nodes" in bad.output
    result = runner.invoke(app, ["validate", str(cfg), "--set", "pcp.nodes=21"])
    assert result.exit_code == 0, result.output
    assert "pre-flight id-vmc-vi:" in result.output and "per step" in result.output


def test_each_warning_is_printed_once_by_plot(write_config, tmp_path):
    """A rank-deficient system with the one-step law: the run prints the id_steps warning once, and plot, which
    reads the run's files and builds nothing (issue 25), prints it not at all."""
    data = load_yaml("double_integrator.yaml")
    data.update(methods=["id-vmc-vi"])
    data["solver"]["id_steps"] = 1
    data["solver"]["backend"] = "numpy"  # nothing to compile
    data["grid"]["nodes"] = 11
    data["pcp"]["nodes"] = 11
    data["simulation"]["horizon"] = 0.3
    out = tmp_path / "run"
    first = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert first.output.count("warning: solver.id_steps") == 1, first.output
    result = runner.invoke(app, ["plot", str(out)])
    assert result.exit_code == 0, result.output
    assert result.output.count("warning: solver.id_steps") == 0, result.output


def test_angles_are_plotted_wrapped_toward_their_command():
    t = np.arange(6) * 0.1
    command = np.zeros(6)
    angle = np.array([np.pi - 0.1, np.pi + 0.1, 2 * np.pi, 2 * np.pi + 0.05, 4 * np.pi, -2 * np.pi])
    t2, y = wrapped_angle_line(t, angle, command)
    finite = y[np.isfinite(y)]
    assert np.all(np.abs(finite) <= np.pi + 1e-12)
    np.testing.assert_allclose(finite[2:], [0.0, 0.05, 0.0, 0.0], atol=1e-12)  # 2 pi from the command: on it
    assert np.isnan(y).sum() == 1 and len(t2) == len(t) + 1  # a break at the seam between pi - 0.1 and pi + 0.1
    t3, y3 = wrapped_angle_line(t, np.full(6, 0.3 + 2 * np.pi), np.full(6, 0.2))
    np.testing.assert_allclose(y3, 0.3, atol=1e-12)
    assert len(t3) == 6


def test_no_paper_bars_without_a_paper_reference():
    ours = pd.DataFrame({"method": ["id-vi"], "metric": ["cpu_time_per_step"], "source": ["vmcdp"], "value": [1e-3]})
    assert [s for _, s, _ in bar_sources(ours)] == ["vmcdp"]
    both = pd.concat([ours, ours.assign(source="paper")])
    assert [s for _, s, _ in bar_sources(both)] == ["vmcdp", "paper"]


def test_dry_run_prints_the_preflight_and_writes_nothing(write_config, tmp_path):
    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"]))
    out = tmp_path / "never"
    result = runner.invoke(app, ["run", str(cfg), "--dry-run", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "pre-flight id-vmc-vi:" in result.output and "per run of 3 steps" in result.output
    assert not out.exists()


def test_the_quadrotor_is_diagnosed_at_hover_not_at_zero_thrust():
    """At zero thrust the attitude does not steer x (no r gives the r-step map rank 6); about the steady
    control of each operating point (hover, m g / 2 per rotor) it does, so auto finds an index and validate
    calls nothing uncontrollable (issue 24)."""
    import warnings

    from vmcdp_cli.model import multistep
    from vmcdp_cli.spec.id_steps import id_law_diagnosis
    from vmcdp_cli.errors import ConfigWarning
    from vmcdp_cli.model.grid import Grid

    data = load_yaml("benchmarks/planar_quadrotor.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        spec = parse_config(data)
    system = build_scenario(spec).problem.system
    theta = np.zeros(0)
    ops = np.array([spec.simulation.initial_state, spec.command.steps[0].value], dtype=float)
    np.testing.assert_allclose(multistep.steady_controls(system, ops, theta), 9.81 / 2, atol=1e-9)  # hover
    at_zero = multistep.diagnose(system, ops, theta)  # the former diagnosis: U = 0
    assert at_zero.index is None
    diag = id_law_diagnosis(spec, system)
    assert diag.index is not None and diag.operating_points == 2 and not diag.invertible
    grid = Grid.uniform(spec.grid.lower, spec.grid.upper, spec.grid.nodes)
    assert diag.samples == len(multistep.sample_states(grid, np.zeros((0, 6)))) + 2


def test_rank_advice_names_only_methods_that_accept_the_problem():
    """The Dubins car (minimum time, auto): no lqr, which refuses minimum time, and no auto, which is what is set."""
    from vmcdp_cli.errors import ConfigWarning

    with pytest.warns(ConfigWarning) as got:
        parse_config(load_yaml("benchmarks/dubins_disc.yaml"))
    text = " ".join(str(w.message) for w in got if "solver.id_steps" in str(w.message))
    assert "not controllable in that sense" in text
    assert "use vi" in text and "lqr" not in text and "id_steps: auto" not in text
