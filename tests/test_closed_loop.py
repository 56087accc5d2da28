"""Coarse closed loops of Example 1 with every method."""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.experiment.simulate import simulate

from .conftest import coarse_uav


@pytest.fixture(scope="module")
def runs():
    data = coarse_uav(nodes=9, action_nodes=9, horizon=8.0, methods=["vi", "id-vi", "id-vmc-vi"])
    # a faster adaptation than the paper-resolution config, so that 8 s suffice on a coarse grid
    data["adaptation"]["step_size"] = [5e-3, 5e-3, 5e-3, 5e-4, 5e-4, 5e-4]
    sc = build_scenario(parse_config(data))
    out = {}
    for method in sc.methods:
        rows: list[dict] = []
        out[method] = (simulate(sc, method, rows.append), rows)
    return sc, out


@pytest.mark.parametrize("method", ["vi", "id-vi", "id-vmc-vi"])
def test_controls_never_exceed_the_limits(runs, method):
    _, out = runs
    u = np.array([[r[f"u{i}"] for i in range(3)] for r in out[method][1]])
    assert len(u) == 80
    assert np.all(np.abs(u) <= 0.8 + 1e-12)


@pytest.mark.parametrize("method,tol", [("id-vi", 0.02), ("id-vmc-vi", 0.02)])
def test_ends_near_the_command(runs, method, tol):
    """The ID methods land on the command (a node) and hold it."""
    _, out = runs
    assert out[method][0].final_error <= tol


def test_vi_stays_within_half_a_state_cell_of_the_command(runs):
    """VI cannot hold the command exactly on a 9-node action grid (0.2 N m apart), but its value
    table resolves the state to one cell of the 9-node state grid: over the last 2 s the state stays
    within half a cell diagonal (0.433 rad/s) of the command. The bound comes from the grid, not from
    an observed run (last-2-s maximum observed: 0.283)."""
    sc, out = runs
    bound = 0.5 * float(np.linalg.norm(sc.problem.state_grid.spacing))
    z_d = sc.command(0.0)
    rows = out["vi"][1]
    errors = [np.linalg.norm([r[f"x{i}"] for i in range(3)] - z_d) for r in rows[-20:]]
    assert max(errors) <= bound
    assert out["vi"][0].final_error <= bound


@pytest.mark.parametrize("method", ["vi", "id-vi", "id-vmc-vi"])
def test_adaptation_reduces_the_parameter_error(runs, method):
    summary = runs[1][method][0]
    assert summary.param_error_final < 0.8 * summary.param_error_initial


def test_performance_index_is_the_sum_of_stage_costs(runs):
    _, out = runs
    for summary, rows in out.values():
        assert summary.performance_index == pytest.approx(sum(r["stage_cost"] for r in rows), rel=1e-12)


def test_rising_phase_saturates_and_costs_match_eq_49(runs):
    sc, out = runs
    first = out["id-vmc-vi"][1][0]
    assert [first["u0"], first["u1"], first["u2"]] == [0.8, 0.8, 0.8]
    # L = T [(x_d - x)^T Q (x_d - x) + u^T R u] at x = 0, x_d = (2, 2, 1), u = 0.8 (1, 1, 1)
    assert first["stage_cost"] == pytest.approx(0.1 * (9.0 + 0.01 * 3 * 0.64), rel=1e-12)


def test_adaptation_without_steps_leaves_the_estimate(runs):
    sc, _ = runs
    data = coarse_uav(horizon=1.0, methods=["id-vmc-vi"])
    data["adaptation"]["enabled"] = False
    sc2 = build_scenario(parse_config(data))
    rows: list[dict] = []
    summary = simulate(sc2, "id-vmc-vi", rows.append)
    assert summary.param_error_final == pytest.approx(summary.param_error_initial)
