"""Issue 16: never through an obstacle.

The constraint-safe fallback, executed-step violations reported as failures, the VMC line
kept clear by the tangent construction, and user waypoints; on coarse versions of
``configs/point_obstacle.yaml`` (a planar point ``x+ = x + T u`` around a disc on the straight line).
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.constraints import CircleObstacle
from vmcdp_cli.model.reference import blocking_obstacles, clear_reference, tangent_feet
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning.fallback import NoSafeControlError, candidate_controls, distance_to_go, safe_fallback

from .conftest import load_yaml

runner = CliRunner()
CENTER = np.array([2.5, 2.5])


def coarse_point(**changes) -> dict:
    """configs/point_obstacle.yaml on an 11 x 11 grid, 11 PCP nodes and 5 actions per axis."""
    data = load_yaml("point_obstacle.yaml")
    data["grid"]["nodes"] = 11
    data["pcp"]["nodes"] = 11
    data["action_grid"]["nodes"] = 5
    for key, value in changes.items():
        section, field = key.split("__")
        data[section][field] = value
    return data


def run_all(data: dict, methods: list[str]) -> dict:
    sc = build_scenario(parse_config(data | {"methods": methods}))
    out = {}
    for m in methods:
        rows: list[dict] = []
        out[m] = (simulate(sc, m, rows.append), rows)
    return out


def point_clearance(rows: list[dict]) -> float:
    xy = np.array([[r["x0"], r["x1"]] for r in rows])
    return float(np.min(np.hypot(*(xy - CENTER).T)) - 1.0)


@pytest.fixture(scope="module")
def issue_case():
    return run_all(coarse_point(), ["vi", "id-vi", "id-vmc-vi"])


# ------------------------------------------------------------- the issue's case
@pytest.mark.parametrize("method", ["vi", "id-vi", "id-vmc-vi"])
def test_every_method_arrives_without_collision(issue_case, method):
    summary, rows = issue_case[method]
    assert summary.status == "complete"
    assert summary.reached and summary.arrival_time < 15.0
    assert summary.violating_steps == 0
    assert summary.min_clearance["O1"] >= 0.0  # segments of the executed path, not just samples
    assert point_clearance(rows) >= 0.0
    assert all(r["violated"] == "" for r in rows)


def test_id_vmc_vi_arrives_via_the_automatic_reference(issue_case):
    summary, rows = issue_case["id-vmc-vi"]
    assert summary.infeasible_steps == 0  # the re-chosen line always had a feasible candidate
    refs = np.array([[r["reference0"], r["reference1"]] for r in rows])
    states = np.array([[r["x0"], r["x1"]] for r in rows])
    rechosen = np.linalg.norm(refs - states, axis=1) > 1e-9
    assert rechosen[0]  # the line from the start to (5, 5) crosses O1, so the reference moved off the state
    assert not rechosen[-1]  # once past the obstacle the paper's rule (the current state) is back
    ob = CircleObstacle((2.5, 2.5), 1.0)
    # property: every VMC line used, reference -> command, clears the obstacle
    assert np.all(ob.segment_clearance(refs, np.broadcast_to([5.0, 5.0], refs.shape)) > -1e-9)
    # the re-chosen references lie on a tangent from the command, inflated by the 1 % margin
    for ref in refs[rechosen]:
        d = np.array([5.0, 5.0]) - ref
        dist = abs(d[0] * (CENTER[1] - ref[1]) - d[1] * (CENTER[0] - ref[0])) / np.linalg.norm(d)
        assert dist == pytest.approx(1.01, abs=1e-9)


def test_without_the_automatic_reference_the_fallback_goes_around():
    """The issue's failure mode (every candidate infeasible) now uses the constraint-safe fallback."""
    summary, rows = run_all(coarse_point(reference__keep_clear=False), ["id-vmc-vi"])["id-vmc-vi"]
    assert summary.infeasible_steps > 0
    assert {r["fallback"] for r in rows if not r["feasible"]} - {""}
    assert summary.status == "complete" and summary.reached
    assert summary.min_clearance["O1"] >= 0.0 and point_clearance(rows) >= 0.0


# ------------------------------------------------------------- the fallback itself
def test_fallback_never_steps_into_the_obstacle_and_makes_progress():
    sc = build_scenario(parse_config(coarse_point()))
    problem = sc.problem
    theta = np.zeros(0)
    # in front of the obstacle on the line to (5, 5): the ID law toward the command would enter the disc
    for x in ([1.7, 1.7], [1.78, 1.8], [1.45, 2.5], [2.5, 1.45]):
        x = np.array(x)
        u_id = problem.system.id_control(x[None], np.array([5.0, 5.0]), theta)[0]
        x_id = problem.system.step(x[None], u_id, theta)
        assert problem.constraints.segment_violated(x[None], x_id)[0]  # the old fallback's step
        u, info = safe_fallback(problem, x, np.array([5.0, 5.0]), theta, 0, True)
        x_next = problem.system.step(x[None], u[None], theta)
        assert not problem.constraints.segment_violated(x[None], x_next)[0]
        assert not info.feasible and info.extra["progress"] > 0.0
        np.testing.assert_allclose(info.target, x_next[0], atol=1e-12)  # the ID law toward it gives u


def test_fallback_rejects_the_best_end_point_when_its_segment_jumps_over_a_disc():
    """A disc small enough to step over: the best end point lies beyond it, outside it, on a crossing segment.

    A fallback that checks end points only would apply that control (the planted bug of issue 31).
    """
    small = {"center": [1.05, 1.05], "radius": 0.02, "name": "O1"}
    problem = build_scenario(parse_config(coarse_point(constraints__obstacles=[small]))).problem
    disc = problem.constraints.obstacles[0]
    theta, x, z_d = np.zeros(0), np.array([1.0, 1.0]), np.array([5.0, 5.0])
    # the trap: among the candidates whose end point is outside the disc, the one of most progress
    # crosses it (the saturated ID law toward the command, (1, 1) -> (1.1, 1.1), through the centre)
    u_all, _ = candidate_controls(problem, x, z_d, theta)
    ends = problem.system.step(np.repeat(x[None], len(u_all), axis=0), u_all, theta)
    outside = ~disc.violated(ends)
    progress = distance_to_go(problem, x[None], z_d, (0, 1))[0] - distance_to_go(problem, ends, z_d, (0, 1))
    best = np.flatnonzero(outside)[np.argmax(progress[outside])]
    assert disc.segment_violated(x[None], ends[best][None])[0]
    crossing = disc.segment_violated(np.repeat(x[None], len(u_all), axis=0), ends)
    assert (outside & ~crossing).any()  # and a control that goes past the disc exists

    u, info = safe_fallback(problem, x, z_d, theta, 0, True)
    x_next = problem.system.step(x[None], u[None], theta)
    assert disc.segment_clearance(x[None], x_next)[0] >= 0.0
    assert not info.feasible and info.extra["progress"] > 0.0
    # the best of the controls that clear the disc along their whole step
    clear = outside & ~crossing
    np.testing.assert_allclose(info.extra["progress"], np.max(progress[clear]), rtol=0, atol=1e-12)


def test_no_safe_control_raises_and_names_the_constraint():
    data = _drifting_box()
    sc = build_scenario(parse_config(data))
    with pytest.raises(NoSafeControlError, match="state_bounds"):
        safe_fallback(sc.problem, np.array([2.95]), np.array([2.0]), np.zeros(0), 0, True)


def _drifting_box(methods=("id-vi", "id-vmc-vi")) -> dict:
    """x+ = x + T (u + 2) with |u| <= 1: the state moves right by at least T per step, out of x <= 3."""
    return {
        "name": "drift_box",
        "system": {"kind": "expression", "states": ["p"], "controls": ["u"], "drift": ["p + 2 * T"],
                   "input_matrix": [["T"]], "u_lower": [-1.0], "u_upper": [1.0]},
        "cost": {"kind": "quadratic", "Q": [1.0], "R": [0.01]},
        "constraints": {"state_bounds": {"lower": [-1.0], "upper": [3.0], "dims": [0]}},
        "grid": {"lower": [-1.0], "upper": [3.0], "nodes": 21},
        "pcp": {"nodes": 11, "v_max": 1.0},
        "command": {"steps": [{"t": 0.0, "value": [2.0]}]},
        "solver": {"lookahead": {"max_steps": 40, "reach_tol": 0.001}},
        "adaptation": {"enabled": False},
        "simulation": {"dt": 0.1, "horizon": 5.0, "initial_state": [0.0], "target_tol": 0.05},
        "methods": list(methods),
    }  # fmt: skip


@pytest.mark.parametrize("method", ["id-vi", "id-vmc-vi"])
def test_no_safe_control_exits_1_keeps_rows_and_executes_no_violating_step(write_config, tmp_path, method):
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(_drifting_box())), "-m", method, "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert "no admissible control" in result.output and "state_bounds" in result.output
    assert f"{method}: step " in result.output
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) > 5
    p = np.array([float(r["x0"]) for r in rows])
    u = np.array([float(r["u0"]) for r in rows])
    p_next = p + 0.1 * (u + 2.0)
    assert np.all(p_next <= 3.0) and all(r["violated"] == "" for r in rows)  # nothing violating was executed
    with (out / "summary.csv").open() as fh:
        assert next(csv.DictReader(fh))["status"] == "failed"
    assert json.loads((out / "manifest.json").read_text())["status"] == "failed"


# ------------------------------------------------------- violations are failures
def _mismatched_plant() -> dict:
    """The plant moves three times as far as the model thinks: the nominal plan stays inside x <= 1, the plant not."""
    data = _drifting_box(methods=("id-vmc-vi", "id-vi"))
    data["system"].update(parameters=["k"], drift=["p"], input_matrix=[["T * k"]])
    data["adaptation"] = {"enabled": False, "true_values": [3.0], "initial_estimate": [1.0]}
    data["constraints"]["state_bounds"] = {"lower": [-1.0], "upper": [1.0], "dims": [0]}
    data["grid"] = {"lower": [-1.0], "upper": [1.0], "nodes": 21}
    data["command"]["steps"][0]["value"] = [0.95]
    data["simulation"].update(horizon=1.5, target_tol=0.01)
    return data


def test_an_executed_violation_is_a_failure_after_all_methods(write_config, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(_mismatched_plant())), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "constraint_violated" in result.output and "state_bounds" in result.output
    assert "violating" in result.output  # the printed summary shows it
    with (out / "summary.csv").open() as fh:
        summary = list(csv.DictReader(fh))
    assert [s["method"] for s in summary] == ["id-vmc-vi", "id-vi"]  # the second method still ran
    for s in summary:
        assert s["status"] == "constraint_violated" and s["reached"] == "False"
        assert int(s["violating_steps"]) >= 1
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert manifest["method_status"] == {"id-vmc-vi": "constraint_violated", "id-vi": "constraint_violated"}
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    flagged = [r for r in rows if r["violated"]]
    # brute force: the rows flagged are exactly those whose executed step ends outside the box
    for r in rows:
        p_next = float(r["x0"]) + 0.1 * 3.0 * float(r["u0"])
        assert bool(r["violated"]) == (not -1.0 <= float(r["x0"]) <= 1.0 or not -1.0 <= p_next <= 1.0)
    assert flagged


# -------------------------------------------------------------- reference geometry
def test_tangent_feet_lie_on_tangents_and_clear_line():
    ob = CircleObstacle((2.5, 2.5), 1.0, (0, 1), "O1")
    feet = tangent_feet(np.zeros(2), np.array([5.0, 5.0]), ob, 0.0)
    assert len(feet) == 2
    for f in feet:
        # the line from the foot to the command is tangent: clearance 0, and the foot is the perpendicular foot
        assert abs(ob.segment_clearance(f[None], np.array([[5.0, 5.0]]))[0]) < 1e-12
        assert abs(f @ (np.array([5.0, 5.0]) - f)) < 1e-9


def test_clear_line_keeps_the_reference():
    ob = CircleObstacle((2.5, 2.5), 1.0, (0, 1), "O1")
    base = np.array([0.0, 4.0])
    assert clear_reference(base, np.array([5.0, 5.0]), (ob,), 0.01) is base


def test_two_obstacles_one_after_another():
    """The tangent line to the first blocking obstacle crosses a second; the rule moves on to a line clear of both."""
    near = CircleObstacle((2.0, 2.0), 0.8, (0, 1), "A")
    far = CircleObstacle((3.6, 3.0), 0.8, (0, 1), "B")
    z_d = np.array([5.0, 5.0])
    ref = clear_reference(np.zeros(2), z_d, (near, far), 0.01)
    assert not blocking_obstacles(ref, z_d, (near, far))
    assert len(blocking_obstacles(np.zeros(2), z_d, (near, far))) == 2


# ------------------------------------------------------------ Example 2 unchanged
def test_example_2_line_is_never_blocked_so_nothing_changes():
    data = load_yaml("skid_steer.yaml")
    data["grid"]["nodes"] = 25
    data["pcp"]["nodes"] = 25
    data["methods"] = ["id-vmc-vi"]
    runs = {}
    for keep in (True, False):
        data["reference"]["keep_clear"] = keep
        sc = build_scenario(parse_config(data))
        rows: list[dict] = []
        runs[keep] = (simulate(sc, "id-vmc-vi", rows.append), rows)
    (s_on, rows_on), (s_off, rows_off) = runs[True], runs[False]
    tangent = [4 * np.sqrt(14) - 8, 0.0]
    for r in rows_on:
        np.testing.assert_allclose([r["reference0"], r["reference1"]], tangent, atol=1e-12)
    keys = [k for k in rows_on[0] if k not in ("plan_s",)]
    assert [[repr(r[k]) for k in keys] for r in rows_on] == [[repr(r[k]) for k in keys] for r in rows_off]  # last digit
    assert s_on.arrival_time == s_off.arrival_time and s_on.infeasible_steps == 0


# ----------------------------------------------------------------------- waypoints
def test_user_waypoints_are_reached_in_order():
    data = coarse_point()
    data["constraints"]["obstacles"] = []
    data["command"]["waypoints"] = [[0.0, 4.0], [4.0, 4.0]]
    data["command"]["steps"] = [{"t": 0.0, "value": [4.0, 1.0]}]
    data["simulation"]["horizon"] = 20.0
    for method, (summary, rows) in run_all(data, ["vi", "id-vi", "id-vmc-vi"]).items():
        assert summary.reached, method
        xy = np.array([[r["x0"], r["x1"]] for r in rows])
        seq = [int(r["waypoint"]) for r in rows]
        assert seq[0] == 0 and seq[-1] == -1
        assert all(b == a or (a, b) in ((0, 1), (1, -1)) for a, b in zip(seq, seq[1:]))  # in order, none skipped
        first = [seq.index(1), seq.index(-1)]
        # the state was within target_tol of each waypoint when the next one took over
        assert np.linalg.norm(xy[first[0]] - [0.0, 4.0]) <= 0.1 + 1e-12
        assert np.linalg.norm(xy[first[1]] - [4.0, 4.0]) <= 0.1 + 1e-12
        # the planner's command is the active waypoint
        assert [rows[0]["xd0"], rows[0]["xd1"]] == [0.0, 4.0]
        assert summary.arrival_time > first[1] * 0.1


@pytest.mark.parametrize(
    "waypoint,message",
    [([1.0], "must have 2 entries"), ([6.0, 1.0], "outside the grid"), ([2.5, 2.4], "inside constraints.obstacles.0"),
     ([0.25, 1.0], "grid node")],
)  # fmt: skip
def test_bad_waypoints_are_config_errors(write_config, waypoint, message):
    data = coarse_point()
    data["command"]["waypoints"] = [waypoint]
    result = runner.invoke(app, ["validate", str(write_config(data)), "--no-preflight"])
    assert result.exit_code == 2
    assert "command.waypoints.0:" in result.output and message in result.output


# ------------------------------------------------------------------------ validate
def test_validate_warns_when_the_initial_line_crosses_an_obstacle(tmp_path):
    from .conftest import CONFIGS

    result = runner.invoke(app, ["validate", str(CONFIGS / "point_obstacle.yaml"), "--no-preflight"])
    assert result.exit_code == 0
    assert "warning:" in result.output and "crosses O1" in result.output and "re-choose" in result.output
    quiet = runner.invoke(app, ["validate", str(CONFIGS / "skid_steer.yaml"), "--no-preflight"])
    assert quiet.exit_code == 0 and "warning" not in quiet.output


def test_validate_says_the_fallback_is_used_without_keep_clear(write_config):
    result = runner.invoke(app, ["validate", str(write_config(coarse_point(reference__keep_clear=False))), "--no-preflight"])
    assert result.exit_code == 0
    assert "crosses O1" in result.output and "constraint-safe fallback" in result.output


def test_printed_summary_shows_status_clearance_and_infeasible_steps(write_config, tmp_path):
    data = coarse_point(reference__keep_clear=False)
    data["methods"] = ["id-vmc-vi"]
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    for word in ("status", "min clearance", "infeasible", "complete", "plan first"):
        assert word in result.output


@pytest.mark.parametrize(
    "obstacles",
    [
        [{"center": [1.5, 1.5], "radius": 0.6, "name": "A"}, {"center": [3.5, 3.5], "radius": 0.6, "name": "B"}],
        [{"center": [2.0, 2.2], "radius": 0.7, "name": "A"}, {"center": [3.0, 2.8], "radius": 0.7, "name": "B"}],
        [{"center": [2.5, 2.5], "radius": 1.0, "name": "A"}, {"center": [4.0, 1.8], "radius": 0.6, "name": "B"},
         {"center": [1.0, 3.8], "radius": 0.6, "name": "C"}],
    ],
    ids=["in-series", "overlapping-pair", "three"],
)  # fmt: skip
def test_several_obstacles_are_passed_one_after_another(obstacles):
    data = coarse_point()
    data["constraints"]["obstacles"] = obstacles
    data["grid"]["nodes"] = 21
    data["pcp"]["nodes"] = 21
    summary, rows = run_all(data, ["id-vmc-vi"])["id-vmc-vi"]
    assert summary.status == "complete" and summary.reached
    assert min(summary.min_clearance.values()) >= 0.0
    xy = np.array([[r["x0"], r["x1"]] for r in rows])
    for ob in obstacles:
        assert np.min(np.hypot(*(xy - ob["center"]).T)) >= ob["radius"]
