"""End-to-end tests of the command line with Typer's CliRunner."""

import csv
import json
import os
import stat

import pytest
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app

from .conftest import SMOKE_TARGET_TOL, coarse_uav

runner = CliRunner()

TRAJECTORY_REQUIRED = ["method", "step", "t", "x0", "x1", "x2", "xd0", "xd1", "xd2", "u0", "u1", "u2"]
TRAJECTORY_REQUIRED += [f"theta{i}" for i in range(6)] + ["plan_s", "sweeps", "lookahead_steps", "stage_cost"]
SUMMARY_REQUIRED = [
    "method", "steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_max", "table_bytes",
    "peak_bytes", "final_error", "converged",
]  # fmt: skip


def _tiny(write_config, **kw):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=0.5, methods=["id-vmc-vi", "id-vi"], target_tol=SMOKE_TARGET_TOL)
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
    assert runner.invoke(app, ["validate", str(_tiny(write_config)), "--no-preflight"]).exit_code == 0
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    assert "grid" in schema["properties"]


@pytest.mark.parametrize("name", ["uav.yaml", "skid_steer.yaml", "drag_velocity.yaml"])
def test_shipped_configs_validate(name):
    from .conftest import CONFIGS

    assert runner.invoke(app, ["validate", str(CONFIGS / name), "--no-preflight"]).exit_code == 0


def test_expression_config_runs_all_methods_on_a_coarse_grid(write_config, tmp_path):
    from .conftest import load_yaml

    data = load_yaml("drag_velocity.yaml")
    data["grid"]["nodes"] = 15  # [-1.5, 2] in steps of 0.25 keeps the commands as nodes
    data["action_grid"]["nodes"] = 9
    data["simulation"]["horizon"] = 1.0
    data["command"]["steps"] = data["command"]["steps"][:1]  # a 1 s run meets the first command only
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
    result = runner.invoke(app, ["run", str(CONFIGS / "uav.yaml"), "-m", "vi", "--dry-run", "--no-preflight", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "vi: search space 68921 states x 68921 actions" in result.output
    assert "name: uav" in result.output
    assert not out.exists()


# ------------------------------------------------------------ write, then publish (issue 18)
def test_a_published_directory_has_the_mode_mkdir_gives(write_config, tmp_path):
    """Results are staged in a private temporary directory; the published one must not stay 0o700."""
    cfg = _tiny(write_config, methods=["id-vmc-vi"])
    old = os.umask(0o022)
    try:
        assert runner.invoke(app, ["run", str(cfg), "--out", str(tmp_path / "run")]).exit_code == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "run").stat().st_mode) == 0o755


def test_overwrite_replaces_the_whole_directory(write_config, tmp_path):
    """A compare directory overwritten by a run keeps none of its old files (issue 18 item 6)."""
    cfg = _tiny(write_config, methods=["id-vmc-vi"])
    out = tmp_path / "out"
    run = tmp_path / "run"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(run)]).exit_code == 0
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(run), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert runner.invoke(app, ["plot", str(out)]).exit_code == 0
    assert (out / "table.csv").is_file() and (out / "plots").is_dir()
    assert runner.invoke(app, ["run", str(cfg), "--out", str(out), "--overwrite"]).exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "manifest.json", "summary.csv", "trajectory.csv"]
    assert json.loads((out / "manifest.json").read_text())["vmcdp_result"] == "run"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging, old copy or lock left


def test_default_run_directories_are_unique(write_config, tmp_path, monkeypatch):
    """Two runs started in the same second get different directories (issue 18 item 15)."""
    import importlib

    cli = importlib.import_module("vmcdp_cli.cli.app")  # the module: vmcdp_cli.cli.app is also the Typer object's name

    monkeypatch.chdir(tmp_path)
    names = {cli._default_out("runs", "cfg.yaml") for _ in range(50)}
    assert len(names) == 50
    cfg = _tiny(write_config, methods=["id-vmc-vi"])
    for _ in range(2):
        assert runner.invoke(app, ["run", str(cfg)]).exit_code == 0
    assert len(list((tmp_path / "results" / "runs").iterdir())) == 2


def test_a_second_writer_on_the_same_out_is_refused(write_config, tmp_path):
    """While one writer holds --out, another exits 2 and the first one's directory is untouched (issue 18 item 4)."""
    from vmcdp_cli.store.outdir import OutputDirectory

    out = tmp_path / "run"
    holder = OutputDirectory(out, overwrite=True)
    stage = holder.open()
    try:
        result = runner.invoke(app, ["run", str(_tiny(write_config)), "--out", str(out), "--overwrite"])
        assert result.exit_code == 2, result.output
        assert "another vmcdp process is writing to" in result.output
        assert stage.is_dir() and not out.exists()
    finally:
        holder.discard()
        holder.release()
    assert runner.invoke(app, ["run", str(_tiny(write_config)), "-m", "id-vmc-vi", "--out", str(out)]).exit_code == 0


def test_atomic_write_keeps_the_old_file_when_the_write_fails(tmp_path, monkeypatch):
    import os

    from vmcdp_cli.store import outdir

    path = tmp_path / "manifest.json"
    outdir.atomic_write_text(path, '{"status": "complete"}\n')

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        outdir.atomic_write_text(path, '{"status": "running"}\n')
    assert json.loads(path.read_text()) == {"status": "complete"}
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.json"]


def test_a_method_that_does_not_complete_exits_1_after_the_others_ran(write_config, tmp_path, monkeypatch):
    """Any status other than complete (here a planted constraint_violated) -> exit 1, every method run and kept."""
    import vmcdp_cli.experiment.runner as runner_module

    real = runner_module.simulate

    def planted(scenario, method, write_row, on_step=None):
        summary = real(scenario, method, write_row, on_step)
        if method == "id-vmc-vi":
            summary.status = "constraint_violated"
        return summary

    monkeypatch.setattr(runner_module, "simulate", planted)
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(_tiny(write_config)), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "id-vmc-vi: ended with status constraint_violated" in result.output
    with (out / "summary.csv").open() as fh:
        assert [(r["method"], r["status"]) for r in csv.DictReader(fh)] == [
            ("id-vmc-vi", "constraint_violated"), ("id-vi", "complete")
        ]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert manifest["method_status"] == {"id-vmc-vi": "constraint_violated", "id-vi": "complete"}


def test_a_failed_method_does_not_stop_the_next_one(write_config, tmp_path, monkeypatch):
    import vmcdp_cli.experiment.runner as runner_module
    from vmcdp_cli.errors import SimulationError

    real = runner_module.simulate

    def planted(scenario, method, write_row, on_step=None):
        if method == "id-vmc-vi":
            raise SimulationError("id-vmc-vi: planted failure")
        return real(scenario, method, write_row, on_step)

    monkeypatch.setattr(runner_module, "simulate", planted)
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(_tiny(write_config)), "--out", str(out)])
    assert result.exit_code == 1 and "planted failure" in result.output
    with (out / "summary.csv").open() as fh:
        assert [(r["method"], r["status"]) for r in csv.DictReader(fh)] == [("id-vmc-vi", "failed"), ("id-vi", "complete")]


def test_compare_without_paper_reference_has_no_paper_columns(write_config, tmp_path):
    """Issue 13: a config that reproduces no paper table gets vmcdp's columns only, no columns of dashes."""
    cfg = _tiny(write_config, methods=["id-vmc-vi", "id-vi"], paper_reference=None)
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vi,id-vmc-vi", "--out", str(out)])
    assert result.exit_code == 0, result.output
    md = (out / "table.md").read_text()
    header = next(line for line in md.splitlines() if line.startswith("| "))
    assert [c.strip() for c in header.strip("|").split("|")] == ["", "ID-VI", "ID-VMC-VI"]
    assert "(paper)" not in md
    rows = [line for line in md.splitlines() if line.startswith("| ") and line != header]
    assert all(len(line.strip("|").split("|")) == 3 for line in rows)


def test_bench_directories_from_before_manifests_can_be_overwritten(write_config, tmp_path):
    from vmcdp_cli.store.outdir import is_vmcdp_result

    old = tmp_path / "bench"
    old.mkdir()
    (old / "bench.csv").write_text("method,search_space_nodes\nid-vmc-vi,41\n")
    assert is_vmcdp_result(old)
    (old / "notes.txt").write_text("mine")
    assert not is_vmcdp_result(old)
    (old / "notes.txt").unlink()
    (old / "bench.csv").write_text("name,value\n")
    assert not is_vmcdp_result(old)


def test_validate_checks_the_methods_named(write_config):
    from .conftest import CONFIGS

    result = runner.invoke(app, ["validate", str(CONFIGS / "skid_steer.yaml"), "-m", "vi", "--no-preflight"])
    assert result.exit_code == 2 and "vi needs the grid to cover the whole state" in result.output


def test_manifests_record_the_command_as_typed(write_config, tmp_path, monkeypatch):
    """issue 26 item 11: `vmcdp ...` and paths relative to the working directory, not the machine's layout."""
    from vmcdp_cli.store.results import command_as_typed

    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL))
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "runs" / "typed"
    argv = ["/some/where/.venv/bin/vmcdp", "run", str(cfg), "--out", str(out), "--set", "simulation.horizon=0.3"]
    monkeypatch.setattr("sys.argv", argv)
    result = runner.invoke(app, argv[1:])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["command_line"] == ["vmcdp", "run", "cfg.yaml", "--out", "runs/typed", "--set",
                                        "simulation.horizon=0.3"]  # fmt: skip
    assert command_as_typed(["python3 -m vmcdp_cli", "sweep", f"--out={out}", "/elsewhere/x"], tmp_path) == [
        "vmcdp", "sweep", "--out=runs/typed", "/elsewhere/x"]  # fmt: skip
