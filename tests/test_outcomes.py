"""Honest outcomes (issue 24): a method that did not do its task never ends ``complete``.

``not_reached`` when the command was not reached within ``simulation.target_tol``, or when more than
half of the executed steps used a fallback; ``vmcdp run`` exits 1; ``compare`` shows the outcome rows
for every problem and takes no ratio against a method that did not reach.
"""

from __future__ import annotations

import csv
import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from vmcdp_cli.experiment import simulate as simulate_module
from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.experiment.simulate import FALLBACK_MAJORITY, MethodSummary, outcome_status, simulate

from .conftest import coarse_uav, load_yaml

runner = CliRunner()


def _short_double_integrator(horizon: float = 0.5, methods=("id-vmc-vi",)) -> dict:
    """configs/double_integrator.yaml on an 11 x 11 grid, stopped after ``horizon`` s: from p = 1 it cannot
    reach 0 in 0.5 s (|f| <= 1 moves it at most T^2/2 * 25 = 0.125)."""
    data = load_yaml("double_integrator.yaml")
    data["grid"]["nodes"] = 11
    data["pcp"]["nodes"] = 11
    data["simulation"]["horizon"] = horizon
    data["methods"] = list(methods)
    return data


def test_outcome_rule_not_reached_and_the_fallback_majority():
    """The rule itself: reached with at most half the steps on the fallback is complete; one step more is not."""
    done = MethodSummary(method="id-vi", steps=10, reached=True, final_error=0.0, arrival_time=1.0)
    assert outcome_status(done, 0.1, True) == ("complete", "")
    done.fallback_steps = int(FALLBACK_MAJORITY * 10)  # exactly half: not "most"
    assert outcome_status(done, 0.1, True)[0] == "complete"
    done.fallback_steps += 1
    status, reason = outcome_status(done, 0.1, True)
    assert status == "not_reached" and "6 of 10 steps used the fallback" in reason
    missed = MethodSummary(method="id-vi", steps=10, reached=False, final_error=0.3)
    status, reason = outcome_status(missed, 0.1, False)
    assert status == "not_reached" and "final error 0.3" in reason and "target_tol = 0.1" in reason
    violated = MethodSummary(method="id-vi", steps=10, reached=False, status="constraint_violated")
    assert outcome_status(violated, 0.1, True)[0] == "constraint_violated"


def test_a_run_that_does_not_reach_ends_not_reached_and_exits_1(write_config, tmp_path):
    cfg = write_config(_short_double_integrator())
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(cfg), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "id-vmc-vi: ended with status not_reached (the command was not reached" in result.output
    with (out / "summary.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["status"] == "not_reached" and row["reached"] == "False"
    assert float(row["final_error"]) > 0.02  # the config's target_tol
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed" and manifest["method_status"] == {"id-vmc-vi": "not_reached"}


def test_the_same_run_long_enough_completes(write_config, tmp_path):
    """The control of the test above: with its 8 s horizon the method reaches and the run exits 0."""
    cfg = write_config(_short_double_integrator(horizon=8.0))
    result = runner.invoke(app, ["run", str(cfg), "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output


def test_most_steps_on_the_fallback_is_not_complete_even_when_reached(monkeypatch):
    """Issue 16's blocked line: 15 of 72 steps on the fallback, it reaches; with the majority rule lowered
    below that share the same run ends not_reached. The counts agree with the trajectory's rows."""
    data = load_yaml("point_obstacle.yaml")
    data["reference"]["keep_clear"] = False
    data["methods"] = ["id-vmc-vi"]
    scenario = build_scenario(parse_config(data))
    rows: list[dict] = []
    summary = simulate(scenario, "id-vmc-vi", rows.append)
    assert summary.reached and summary.status == "complete"
    assert 0 < summary.fallback_steps <= FALLBACK_MAJORITY * summary.steps
    assert summary.fallback_steps == sum(1 for r in rows if r["fallback"]) == summary.infeasible_steps
    share = summary.fallback_steps / summary.steps
    monkeypatch.setattr(simulate_module, "FALLBACK_MAJORITY", share / 2)
    again = simulate(scenario, "id-vmc-vi", [].append)
    assert again.reached and again.status == "not_reached"
    assert f"{again.fallback_steps} of {again.steps} steps used the fallback" in again.reason


def test_compare_shows_outcomes_without_constraints_and_no_ratio_to_a_method_that_did_not_reach(write_config, tmp_path):
    cfg = write_config(_short_double_integrator(methods=("id-vmc-vi", "id-vi")))
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi,id-vi", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "warning: id-vmc-vi ended not_reached" in result.output
    text = (out / "table.md").read_text(encoding="utf-8")
    assert "| Status | not_reached | not_reached |" in text
    assert "| Reached the command | no | no |" in text
    assert "| Arrival time | — | — |" in text
    assert "Time ratio" not in text and "No ratios: ID-VMC-VI did not do its task" in text
    table = pd.read_csv(out / "table.csv")
    assert not table["metric"].str.contains("ratio").any()
    summary = pd.read_csv(out / "summary.csv").set_index("method")
    for metric in ("final_error", "infeasible_steps", "fallback_steps", "violating_steps"):
        for m in ("id-vmc-vi", "id-vi"):
            value = table[(table["method"] == m) & (table["metric"] == metric)]["value"].iloc[0]
            assert value == pytest.approx(float(summary.loc[m, metric]), rel=1e-12), (m, metric)
    assert json.loads((out / "manifest.json").read_text())["method_status"] == {
        "id-vmc-vi": "not_reached", "id-vi": "not_reached"
    }


def test_compare_of_an_unconstrained_problem_shows_the_outcome_rows(write_config, tmp_path):
    data = coarse_uav(horizon=0.3, methods=["id-vmc-vi", "id-vi"])
    assert not data.get("constraints")
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(write_config(data)), "--methods", "id-vmc-vi,id-vi", "--out", str(out)])
    assert result.exit_code == 0, result.output
    text = (out / "table.md").read_text(encoding="utf-8")
    for row in ("| Status |", "| Reached the command |", "| Arrival time |", "| Final error |",
                "| Steps with no feasible candidate |", "| Steps on the fallback |"):  # fmt: skip
        assert row in text, row


def _narrow_grid_double_integrator(method: str) -> dict:
    """The double integrator with a velocity axis of [-0.3, 0.5] and 2 steps off the grid allowed: the
    baselines' closed loops reach v = -0.7 on the way to the command."""
    data = load_yaml("double_integrator.yaml")
    data["grid"] = {"lower": [-0.5, -0.3], "upper": [1.5, 0.5], "nodes": 11}
    data["pcp"]["nodes"] = 11
    data["simulation"]["max_off_grid_steps"] = 2
    data["methods"] = [method]
    return data


@pytest.mark.parametrize("method", ["lqr", "nmpc"])
def test_the_grid_is_no_constraint_on_lqr_or_nmpc(method):
    """The state grid discretises the DP methods; the baselines leave it and still reach (issue 24)."""
    if method == "nmpc":
        pytest.importorskip("casadi")
    data = _narrow_grid_double_integrator(method)
    scenario = build_scenario(parse_config(data))
    rows: list[dict] = []
    summary = simulate(scenario, method, rows.append)
    assert min(r["x1"] for r in rows) < -0.3 - 0.1  # it did leave the grid, for more than 2 steps
    assert sum(1 for r in rows if r["x1"] < -0.3) > 2
    assert summary.status == "complete" and summary.reached



def test_compare_keeps_a_reused_runs_overrides_in_its_label_and_reports_them(write_config, tmp_path):
    """A --from run made with --set pcp.nodes=5 is shown with its own 5 PCP nodes (not this config's 11), and
    the difference is reported in config_mismatches, marked as the run's own --set (issue 24)."""
    cfg = write_config(_short_double_integrator())
    reused = tmp_path / "reused"
    result = runner.invoke(app, ["run", str(cfg), "--set", "pcp.nodes=5", "--out", str(reused)])
    assert result.exit_code == 1 and "not_reached" in result.output  # 0.5 s is too short to arrive
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(reused), "--out", str(out)])
    assert result.exit_code == 0, result.output
    text = (out / "table.md").read_text(encoding="utf-8")
    assert "| Search space | 5 PCP nodes |" in text
    assert "its own --set: pcp.nodes (11 here, 5 there)" in text
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config_mismatches"] == {"id-vmc-vi": ["pcp.nodes (11 here, 5 there) [the run's own --set]"]}


def test_a_sweep_records_a_cell_that_did_not_reach(write_config, tmp_path):
    """A sweep records the per-method not_reached status and its reason (the 0.5 s double integrator cannot
    arrive; the 8 s one does)."""
    cfg = write_config(_short_double_integrator())
    out = tmp_path / "sweep"
    result = runner.invoke(app, ["sweep", str(cfg), "--grid", "simulation.horizon=[0.5, 8.0]", "--workers", "1",
                                 "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out / "sweep.csv")
    assert table["status"].tolist() == ["not_reached", "complete"]
    assert "the command was not reached" in table["reason"].iloc[0]


def test_compare_tabulates_methods_that_failed_partway_with_their_status(tmp_path):
    """The Dubins benchmark: ID-VI and ID-VMC-VI stop at step 19, no admissible control keeping the next step
    clear of the disc. compare still writes its table, each method's Status is ``failed`` and its index says it
    covers only the steps run, and the command exits 1 (a table never hides a failure, nor drops it)."""
    from pathlib import Path

    config = Path(__file__).resolve().parents[1] / "configs" / "benchmarks" / "dubins_disc.yaml"
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(config), "--methods", "id-vi,id-vmc-vi,nmpc", "--out", str(out)])
    assert result.exit_code == 1, result.output
    table = (out / "table.md").read_text(encoding="utf-8")
    status = next(line for line in table.splitlines() if line.startswith("| Status |"))
    assert status == "| Status | failed | failed | failed |"
    index = next(line for line in table.splitlines() if line.startswith("| Performance index |"))
    assert index.count("steps run before it failed") == 3
    # NMPC fails before it has table bytes (NaN in table.csv): the table shows "—", never "nan GiB"
    cells = [c.strip() for line in table.splitlines() if line.startswith("|") for c in line.strip("|").split("|")]
    assert not any(c.lower().startswith("nan") for c in cells)
    summary = pd.read_csv(out / "summary.csv")
    assert summary["status"].tolist() == ["failed", "failed", "failed"] and (summary["steps"] < 150).all()
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["method_status"] == {"id-vi": "failed", "id-vmc-vi": "failed", "nmpc": "failed"}
