"""Figures that fit any config (issue 13, issue 19 item 12) and terminal number formats.

The figures are drawn from hand-written result files (plotting reads files only), so these tests
run no closed loop.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.formatting import format_bytes, format_seconds
from vmcdp_cli.plots.run import command_steps, held, planar_axes, plot_directory, state_bounds

from .conftest import coarse_uav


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


def _write_run(folder, config: dict) -> None:
    """A run directory written by hand: a proportional controller toward the command."""
    scenario = build_scenario(parse_config(config))
    rows, x = [], np.asarray(config["simulation"]["initial_state"], dtype=float)
    for step in range(scenario.steps):
        t = step * 0.1
        xd = scenario.command(t)
        u = np.clip(5.0 * (xd - x), -1.0, 1.0)
        row = {"method": "id-vi", "step": step, "t": t}
        row.update({f"x{i}": v for i, v in enumerate(x)})
        row.update({f"xd{i}": v for i, v in enumerate(xd)})
        row.update({f"u{i}": v for i, v in enumerate(u)})
        rows.append(row)
        x = x + 0.1 * u
    folder.mkdir()
    pd.DataFrame(rows).to_csv(folder / "trajectory.csv", index=False)
    (folder / "config.yaml").write_text(yaml.safe_dump(config))


def test_a_system_without_parameters_gets_no_estimation_figure_and_a_planar_one_gets_a_path(tmp_path):
    run = tmp_path / "run"
    _write_run(run, _planar_point_mass())
    written = sorted(p.name for p in plot_directory(run))
    assert written == ["fig1_states.png", "fig2_controls.png", "fig4_path.png"]


def test_plane_detection():
    assert planar_axes(_planar_point_mass()) == (0, 1)  # states named x and y
    assert planar_axes(coarse_uav()) is None  # angular rates: no plane
    two_states = _planar_point_mass()
    two_states["system"]["states"] = ["p", "v"]
    two_states["system"]["drift"] = ["p", "v"]
    two_states["cost"] = {"kind": "quadratic", "Q": [1.0, 1.0], "R": [0.01, 0.01]}
    assert planar_axes(two_states) is None  # position and velocity are not a plane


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
