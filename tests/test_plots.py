"""Figures that fit any config (issue 13, issue 19 item 12), drawn without building anything (issue 25),
and terminal number formats.

The figures are drawn from hand-written result files (plotting reads files only), so these tests
run no closed loop.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml

import vmcdp_cli.spec.build
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.formatting import format_bytes, format_seconds
from vmcdp_cli.plots.problem_facts import MANIFEST_KEY, ProblemFacts, problem_facts, read_problem_facts
from vmcdp_cli.plots.run import command_steps, held, planar_axes, plot_directory, state_bounds
from vmcdp_cli.store.results import base_manifest

from .conftest import coarse_uav, load_yaml


def _planar_point_mass() -> dict:
    """A planar point mass x+ = x + T u with no uncertain parameters, a state box and two command steps."""
    return {
        "name": "planar",
        "system": {
            "kind": "expression", "states": ["x", "y"], "controls": ["ux", "uy"], "parameters": [],
            "drift": ["x", "y"], "input_matrix": [["T", "0"], ["0", "T"]],
            "u_lower": [-1.0, -1.0], "u_upper": [1.0, 1.0],
        },
        "cost": {"kind": "quadratic", "Q": [1.0, 1.0], "R": [0.01, 0.01]},
        "constraints": {"state_bounds": {"dims": [0, 1], "lower": [-0.5, -0.5], "upper": [1.5, 1.5]}},
        "grid": {"lower": [-1.0, -1.0], "upper": [2.0, 2.0], "nodes": 7},
        "pcp": {"nodes": 5, "v_max": 1.0},
        "command": {"steps": [{"t": 0.0, "value": [1.0, 1.0]}, {"t": 1.0, "value": [0.0, 1.0]}]},
        "adaptation": {"enabled": False},
        "simulation": {"dt": 0.1, "horizon": 2.0, "initial_state": [0.0, 0.0]},
        "methods": ["id-vi"],
    }  # fmt: skip


def _write_run(folder, config: dict, method: str = "id-vi") -> None:
    """A run directory written by hand, as a run writes it (its manifest with the problem's facts).

    The trajectory moves the planning coordinates toward the command (a proportional law on the
    state, controls clipped to the box); the estimation errors decay.
    """
    scenario = build_scenario(parse_config(config))
    system = scenario.problem.system
    plan = list(system.plan_dims)
    rows, x = [], np.asarray(config["simulation"]["initial_state"], dtype=float)
    dt = float(config["simulation"]["dt"])
    for step in range(scenario.steps):
        t = step * dt
        xd = scenario.command(t)
        u = np.clip(np.resize(5.0 * (xd - x[plan]), system.m), system.u_lower, system.u_upper)
        row = {"method": method, "step": step, "t": t}
        row.update({f"x{i}": v for i, v in enumerate(x)})
        row.update({f"xd{i}": v for i, v in enumerate(xd)})
        row.update({f"u{i}": v for i, v in enumerate(u)})
        row.update({f"theta_err{i}": 0.5 * 0.9**step for i in range(system.p)})
        rows.append(row)
        x = x.copy()
        x[plan] += dt * 5.0 * (xd - x[plan])
    folder.mkdir()
    pd.DataFrame(rows).to_csv(folder / "trajectory.csv", index=False)
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    manifest = base_manifest("run") | {"status": "complete", MANIFEST_KEY: problem_facts(scenario)}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _facts(config: dict) -> ProblemFacts:
    """The facts a run of ``config`` writes, as plot reads them."""
    manifest = {MANIFEST_KEY: problem_facts(build_scenario(parse_config(config)))}
    return read_problem_facts(json.loads(json.dumps(manifest)), "manifest.json")


def _refuse_to_build(monkeypatch) -> None:
    """Make every way of building a scenario or a system from a config raise (plotting must need none)."""

    def refuse(*args, **kwargs):
        raise AssertionError("plotting built a scenario")

    import vmcdp_cli.spec.checks
    import vmcdp_cli.spec.load

    for module, names in ((vmcdp_cli.spec.build, ("build_scenario", "build_system", "make_system")),
                          (vmcdp_cli.spec.load, ("parse_config", "load_config", "check_and_build", "load_scenario")),
                          (vmcdp_cli.spec.checks, ("check_consistency",))):
        for name in names:
            monkeypatch.setattr(module, name, refuse)


@pytest.mark.parametrize(
    "config, expected",
    [
        (_planar_point_mass(), ["fig1_states.png", "fig2_controls.png", "fig4_path.png"]),
        (coarse_uav(horizon=1.0), ["fig1_states.png", "fig2_controls.png", "fig3_param_error.png"]),
    ],
    ids=["planar point mass", "Example 1"],
)
def test_plotting_builds_no_scenario_and_still_draws_every_figure(config, expected, tmp_path, monkeypatch):
    """Issue 25: ``vmcdp plot`` reads result files and builds nothing it can read (it rebuilt Example 1 nine times)."""
    run = tmp_path / "run"
    _write_run(run, config, method="id-vmc-vi")
    _refuse_to_build(monkeypatch)
    written = plot_directory(run)
    assert sorted(p.name for p in written) == expected
    assert all(p.stat().st_size > 2000 for p in written)


def test_the_facts_plot_reads_are_the_scenarios():
    """What the run writes for plot is the built system's names, box, planning and angle coordinates."""
    scenario = build_scenario(parse_config(load_yaml("skid_steer.yaml")))
    facts = _facts(load_yaml("skid_steer.yaml"))
    system = scenario.problem.system
    assert facts.kind == "skid_steer"
    assert facts.state_names == tuple(system.state_names) and facts.control_names == tuple(system.control_names)
    assert facts.param_names == tuple(system.param_names) and facts.plan_dims == tuple(system.plan_dims)
    assert facts.angle_dims == tuple(system.angle_dims) == (2,)
    assert np.array_equal(facts.u_lower, system.u_lower) and np.array_equal(facts.u_upper, system.u_upper)
    assert scenario.reference_point is not None
    assert np.array_equal(facts.reference_point, scenario.reference_point)  # bit for bit through the JSON


@pytest.mark.parametrize("without", ["the facts", "a manifest"])
def test_a_directory_of_an_older_vmcdp_is_drawn_by_building_its_scenario_once(without, tmp_path, monkeypatch):
    """A manifest without the facts (an older vmcdp, or files written by hand) is the one case plot builds: once,
    saying so; the figures are those of a directory with the facts."""
    run = tmp_path / "run"
    _write_run(run, _planar_point_mass())
    if without == "a manifest":
        (run / "manifest.json").unlink()
    else:
        manifest = json.loads((run / "manifest.json").read_text())
        del manifest[MANIFEST_KEY]
        (run / "manifest.json").write_text(json.dumps(manifest))
    builds = []
    real = vmcdp_cli.spec.build.build_scenario
    monkeypatch.setattr(vmcdp_cli.spec.build, "build_scenario", lambda spec: builds.append(spec) or real(spec))
    with pytest.warns(UserWarning, match="holds no facts of the problem .* built once from config.yaml"):
        written = sorted(p.name for p in plot_directory(run))
    assert written == ["fig1_states.png", "fig2_controls.png", "fig4_path.png"]
    assert len(builds) == 1


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("state_names", "x", "problem.state_names: must be a list of names"),
        ("u_lower", [-1.0], "problem.u_lower: must be a list of 2 numbers"),
        ("plan_dims", [0, 2], "problem.plan_dims: must be a list of state indices"),
        ("reference_point", [0.0, float("nan")], "problem.reference_point: must be a list of 2 numbers"),
        ("kind", "skid_steer", "describes a 'skid_steer' system; the two files come from different runs"),
    ],
)
def test_malformed_facts_are_refused_naming_the_field(field, value, message, tmp_path):
    run = tmp_path / "run"
    _write_run(run, _planar_point_mass())
    manifest = json.loads((run / "manifest.json").read_text())
    manifest[MANIFEST_KEY][field] = value
    if field == "reference_point":
        manifest[MANIFEST_KEY]["plan_dims"] = [0, 1]
    (run / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ConfigError, match=message):
        plot_directory(run)


def test_a_system_without_parameters_gets_no_estimation_figure_and_a_planar_one_gets_a_path(tmp_path):
    run = tmp_path / "run"
    _write_run(run, _planar_point_mass())
    written = sorted(p.name for p in plot_directory(run))
    assert written == ["fig1_states.png", "fig2_controls.png", "fig4_path.png"]


def test_plane_detection():
    assert planar_axes(_facts(_planar_point_mass())) == (0, 1)  # states named x and y
    assert planar_axes(_facts(coarse_uav())) is None  # angular rates: no plane
    assert planar_axes(_facts(load_yaml("skid_steer.yaml"))) == (0, 1)  # x, y, psi: planned over x and y
    two_states = _planar_point_mass()
    two_states["system"]["states"] = ["p", "v"]
    two_states["system"]["drift"] = ["p", "v"]
    two_states["cost"] = {"kind": "quadratic", "Q": [1.0, 1.0], "R": [0.01, 0.01]}
    assert planar_axes(_facts(two_states)) is None  # position and velocity are not a plane


def test_the_command_is_a_step_over_the_whole_run_and_agrees_with_the_scenario():
    config = _planar_point_mass()
    times, values = command_steps(config, 2.1)
    assert times.tolist() == [0.0, 1.0, 2.1]
    scenario = build_scenario(parse_config(config))
    # the drawn stair (steps-post: value i holds on [times[i], times[i+1])) equals Scenario.command everywhere
    for t in np.linspace(0.0, 2.05, 42):
        i = int(np.searchsorted(times, t + 1e-12, side="right") - 1)
        assert np.array_equal(values[i], scenario.command(t)), t
    assert state_bounds(config) == {0: (-0.5, 1.5), 1: (-0.5, 1.5)}


def test_controls_are_held_for_the_last_step():
    t, u = held(np.array([0.0, 0.1, 0.2]), np.array([1.0, -1.0, 0.5]), 0.1)
    assert np.allclose(t, [0.0, 0.1, 0.2, 0.3]) and u.tolist() == [1.0, -1.0, 0.5, 0.5]


@pytest.mark.parametrize(
    "value, text",
    [(1000 * 1024, "1000 KiB"), (18.4 * 1024, "18.4 KiB"), (3270, "3.19 KiB"), (400, "400 B"), (5 * 2**30, "5.00 GiB")],
)
def test_bytes_print_without_an_exponent(value, text):
    assert format_bytes(value) == text


@pytest.mark.parametrize(
    "value, text",
    [(7.67, "7.67 s"), (1.92e-4, "192 us"), (7.67e-3, "7.67 ms"), (19.07, "19.1 s"), (150.0, "2.50 min")],
)
def test_seconds_print_in_a_fitting_unit(value, text):
    assert format_seconds(value) == text


def test_no_format_ever_uses_an_exponent():
    for v in np.logspace(-9, 7, 400):
        assert "e" not in format_seconds(v).split()[0] and "e" not in format_bytes(v * 1e3).split()[0]
