"""End-to-end tests of the command line with Typer's CliRunner."""

import csv
import json

import pytest
from typer.testing import CliRunner

from vmcdp_cli.cli import app

from .conftest import coarse_uav

runner = CliRunner()

TRAJECTORY_REQUIRED = ["method", "step", "t", "x0", "x1", "x2", "xd0", "xd1", "xd2", "u0", "u1", "u2"]
TRAJECTORY_REQUIRED += [f"theta{i}" for i in range(6)] + ["plan_s", "sweeps", "lookahead_steps", "stage_cost"]
SUMMARY_REQUIRED = [
    "method", "steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_max", "table_bytes",
    "peak_bytes", "final_error", "converged",
]  # fmt: skip


def _tiny(write_config, **kw):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=0.5, methods=["id-vmc-vi", "id-vi"])
    data.update(kw)
    return write_config(data)


def test_run_writes_the_results_contract(write_config, tmp_path):
    cfg = _tiny(write_config)
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(cfg), "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("config.yaml", "manifest.json", "trajectory.csv", "summary.csv"):
        assert (out / name).is_file()
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert set(TRAJECTORY_REQUIRED) <= set(rows[0])
    assert [r["method"] for r in rows].count("id-vi") == 5
    with (out / "summary.csv").open() as fh:
        summary = list(csv.DictReader(fh))
    assert set(SUMMARY_REQUIRED) <= set(summary[0])
    assert [s["method"] for s in summary] == ["id-vmc-vi", "id-vi"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    for key in ("vmcdp_version", "python", "numpy", "command_line", "started", "finished"):
        assert key in manifest


def test_method_option_and_vi_at_a_coarse_grid(write_config, tmp_path):
    cfg = _tiny(write_config)
    out = tmp_path / "vi"
    result = runner.invoke(app, ["run", str(cfg), "--method", "vi", "--out", str(out)])
    assert result.exit_code == 0, result.output
    with (out / "summary.csv").open() as fh:
        assert [s["method"] for s in csv.DictReader(fh)] == ["vi"]


def test_existing_results_are_not_overwritten(write_config, tmp_path):
    cfg = _tiny(write_config)
    out = tmp_path / "run"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(out), "-m", "id-vmc-vi"]).exit_code == 0
    before = (out / "trajectory.csv").read_text()
    result = runner.invoke(app, ["run", str(cfg), "--out", str(out), "-m", "id-vmc-vi"])
    assert result.exit_code == 2
    assert "--overwrite" in result.output
    assert (out / "trajectory.csv").read_text() == before
    assert runner.invoke(app, ["run", str(cfg), "--out", str(out), "-m", "id-vmc-vi", "--overwrite"]).exit_code == 0


def test_bad_config_exits_2_with_the_field_path(write_config, tmp_path):
    data = coarse_uav()
    data["grid"]["nodes"] = 1
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert "grid.nodes: " in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "x").exists()


def test_unknown_method_exits_2(write_config, tmp_path):
    result = runner.invoke(app, ["run", str(_tiny(write_config)), "--method", "dp", "--out", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert "--method" in result.output


def test_set_override_is_saved_in_the_resolved_config(write_config, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(
        app, ["run", str(_tiny(write_config)), "-m", "id-vmc-vi", "--set", "pcp.nodes=11", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "nodes: 11" in (out / "config.yaml").read_text()


def test_runtime_failure_exits_1_and_keeps_rows(write_config, tmp_path):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=5.0, methods=["id-vmc-vi"])
    data["simulation"]["initial_state"] = [10.0, 10.0, 10.0]  # far off the grid, and it cannot return
    data["simulation"]["max_off_grid_steps"] = 3
    out = tmp_path / "fail"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 1
    assert "left the grid" in result.output
    with (out / "trajectory.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 3
    assert json.loads((out / "manifest.json").read_text())["status"] == "failed"


def test_validate_and_schema(write_config):
    assert runner.invoke(app, ["validate", str(_tiny(write_config))]).exit_code == 0
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    assert "grid" in schema["properties"]


@pytest.mark.parametrize("name", ["uav.yaml", "skid_steer.yaml", "drag_velocity.yaml"])
def test_shipped_configs_validate(name):
    from .conftest import CONFIGS

    assert runner.invoke(app, ["validate", str(CONFIGS / name)]).exit_code == 0


def test_expression_config_runs_all_methods_on_a_coarse_grid(write_config, tmp_path):
    from .conftest import load_yaml

    data = load_yaml("drag_velocity.yaml")
    data["grid"]["nodes"] = 15  # [-1.5, 2] in steps of 0.25 keeps the commands as nodes
    data["action_grid"]["nodes"] = 9
    data["simulation"]["horizon"] = 1.0
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 0, result.output
    with (out / "summary.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["method"] for r in rows] == ["id-vmc-vi", "id-vi", "vi"]
    assert all(float(r["param_error_final"]) < float(r["param_error_initial"]) for r in rows)


def test_dry_run_prints_estimates_and_computes_nothing(tmp_path):
    from .conftest import CONFIGS

    out = tmp_path / "never"
    result = runner.invoke(app, ["run", str(CONFIGS / "uav.yaml"), "-m", "vi", "--dry-run", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "vi: search space 68921 states x 68921 actions" in result.output
    assert "name: uav" in result.output
    assert not out.exists()
