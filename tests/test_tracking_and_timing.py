"""Issue 19 items 6 and 7 and issue 13's arrival time.

* per-step times include step 0, ``plan_s_first`` reports it alone, and no timed step runs under tracemalloc;
* errors and arrival use the components the cost tracks, or ``simulation.error_dims``;
* the first arrival is recorded whenever the target is reached, also without ``stop_at_target``.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.costs import ExpressionCost
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning.id_vi import IDVIPlanner
from vmcdp_cli.model.tracking import cost_tracked_dims

runner = CliRunner()


def point_with_clock(**simulation) -> dict:
    """A planar point plus a clock state ``c+ = c + T`` that no control moves; the command asks c = 0."""
    return {
        "name": "point_clock",
        "system": {"kind": "expression", "states": ["px", "py", "c"], "controls": ["ux", "uy"],
                   "drift": ["px", "py", "c + T"], "input_matrix": [["T", 0], [0, "T"], [0, 0]],
                   "u_lower": [-1.0, -1.0], "u_upper": [1.0, 1.0]},
        "cost": {"kind": "quadratic", "Q": [1.0, 1.0, 0.0], "R": [0.01, 0.01]},
        "grid": {"lower": [0.0, 0.0, 0.0], "upper": [2.0, 2.0, 4.0], "nodes": [5, 5, 3]},
        "pcp": {"nodes": 11, "v_max": 1.0},
        "command": {"steps": [{"t": 0.0, "value": [1.5, 1.0, 0.0]}]},
        "solver": {"lookahead": {"max_steps": 40, "reach_tol": 0.001}},
        "adaptation": {"enabled": False},
        "simulation": {"dt": 0.1, "horizon": 3.0, "initial_state": [0.0, 0.0, 0.0], "target_tol": 0.05,
                       "stop_at_target": False} | simulation,
        "methods": ["id-vi"],
    }  # fmt: skip


def _run(data, method="id-vi"):
    sc = build_scenario(parse_config(data))
    rows: list[dict] = []
    return simulate(sc, method, rows.append), rows, sc


# ----------------------------------------------------------------- item 7
def test_tracked_dims_follow_the_cost():
    sc = build_scenario(parse_config(point_with_clock()))
    assert sc.error_dims == (0, 1)  # Q's zero for the clock drops it
    cost = ExpressionCost("(px - px_d)**2 + 0 * py", "ux**2", 0.1, (0, 1, 2), ("px", "py", "c"), ("ux", "uy"), {})
    assert cost_tracked_dims(cost, 3) == (0,)  # py appears, py_d does not
    nothing = ExpressionCost("1", "0", 0.1, (0, 1), ("px", "py"), ("ux",), {})
    assert cost_tracked_dims(nothing, 2) == (0, 1)  # tracks nothing: the whole command counts


def test_arrival_ignores_a_state_the_cost_does_not_track():
    summary, rows, _ = _run(point_with_clock())
    assert summary.reached  # the clock keeps running, the point arrives
    err = np.array([r["error_norm"] for r in rows])
    xy = np.array([[r["x0"], r["x1"]] for r in rows])
    np.testing.assert_allclose(err, np.linalg.norm(xy - [1.5, 1.0], axis=1), atol=1e-12)


def test_error_dims_override_the_cost():
    summary, rows, _ = _run(point_with_clock(error_dims=[0, 1, 2]))
    assert not summary.reached and np.isnan(summary.arrival_time)  # the clock never returns to 0
    r = rows[-1]
    expected = np.linalg.norm([r["x0"] - 1.5, r["x1"] - 1.0, r["x2"]])
    assert r["error_norm"] == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("dims,message", [([3], "0..2"), ([0, 0], "repeat"), ([], "at least one")])
def test_bad_error_dims_are_config_errors(write_config, dims, message):
    result = runner.invoke(app, ["validate", str(write_config(point_with_clock(error_dims=dims))), "--no-preflight"])
    assert result.exit_code == 2
    assert "simulation.error_dims:" in result.output and message in result.output


# ----------------------------------------------------- issue 13: arrival time
def test_first_arrival_is_recorded_without_stop_at_target():
    summary, rows, sc = _run(point_with_clock())
    assert summary.reached and summary.steps == sc.steps  # the run went on after arriving
    # brute force: the first row whose state is within target_tol; its time is the arrival time
    first = next(r for r in rows if r["error_norm"] <= 0.05)
    assert summary.arrival_time == pytest.approx(first["t"], abs=1e-12)


# ----------------------------------------------------------------- item 6
def test_step_0_is_timed_untraced_and_counted(monkeypatch):
    tracing: list[bool] = []
    original = IDVIPlanner.plan

    def plan(self, *args):
        tracing.append(tracemalloc.is_tracing())
        return original(self, *args)

    monkeypatch.setattr(IDVIPlanner, "plan", plan)
    data = point_with_clock()
    data["simulation"]["horizon"] = 1.0
    summary, rows, _ = _run(data, "id-vi")
    assert tracing[0] and not any(tracing[1:])  # one traced call for the peak, every timed step untraced
    assert len(tracing) == len(rows) + 1
    row = summary.row()
    times = np.array([r["plan_s"] for r in rows])
    assert row["timed_steps"] == len(rows) == 10
    assert row["plan_s_first"] == times[0]
    assert row["plan_s_mean"] == pytest.approx(times.mean(), rel=1e-12)
    assert row["plan_s_median"] == pytest.approx(np.median(times), rel=1e-12)
    assert row["peak_bytes"] > 0


def test_the_untimed_peak_call_leaves_the_trajectory_unchanged(monkeypatch):
    """Agreement: the extra traced call plus reset gives the rows of a planner that never made it."""
    data = point_with_clock()
    data["simulation"]["horizon"] = 1.0
    _, with_peak, _ = _run(data, "id-vi")
    monkeypatch.setattr(tracemalloc, "start", lambda *a: None)
    calls = {"n": 0}
    original = IDVIPlanner.plan

    def plan(self, *args):
        calls["n"] += 1
        if calls["n"] == 1:  # the peak call: give back a control without touching the planner
            return np.zeros(2), None
        return original(self, *args)

    monkeypatch.setattr(IDVIPlanner, "plan", plan)
    _, without, _ = _run(data, "id-vi")
    keys = [k for k in with_peak[0] if k != "plan_s"]
    assert [[repr(r[k]) for k in keys] for r in with_peak] == [[repr(r[k]) for k in keys] for r in without]


def test_tracking_error_wraps_angles_and_keeps_only_tracked_components():
    from vmcdp_cli.model.systems.expression import ExpressionSystem
    from vmcdp_cli.model.tracking import tracking_error

    s = ExpressionSystem.from_expressions(
        ["px", "th"], ["v", "w"], [], {}, ["px", "th"], [["T", 0], [0, "T"]], [-1, -1], [1, 1], 0.1, ["th"]
    )  # fmt: skip
    z = np.array([[1.0, np.pi - 0.1], [0.0, 0.0]])
    z_d = np.array([0.0, -np.pi + 0.1])
    np.testing.assert_allclose(tracking_error(s, z, z_d, (0, 1)), [np.hypot(1.0, 0.2), np.hypot(0.0, np.pi - 0.1)])
    np.testing.assert_allclose(tracking_error(s, z, z_d, (1,)), [0.2, np.pi - 0.1])
    assert tracking_error(s, z[0], z_d, (0,)) == 1.0
