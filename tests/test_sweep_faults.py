"""Sweeps that lose nothing and share nothing by accident (issue 26): the output check before removal, one
driver per directory, exact resume under orphans and lost workers, limits and address checks before
anything is written (coarse Example 1, 0.3 s horizon)."""

from __future__ import annotations

import json
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.store.outdir import FileLock, OutputDirectory
from vmcdp_cli.experiment.sweep.run import cell_is_complete, cell_state, prepare_cells, run_cell, run_sweep
from vmcdp_cli.experiment.sweep.definition import Cell, define_sweep

from .conftest import SMOKE_TARGET_TOL, coarse_uav

runner = CliRunner()


@pytest.fixture
def tiny(tmp_path) -> Path:
    data = coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL)
    data["pcp"]["nodes"] = 5
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _sweep(*args):
    return runner.invoke(app, ["sweep", *map(str, args)])


def _one_line_exit_2(result, expected: str) -> None:
    assert result.exit_code == 2, result.output
    assert expected in result.output, result.output
    assert "Traceback" not in result.output


# ------------------------------------------------------------ item 1: --overwrite checks before it removes
def test_overwrite_refuses_a_directory_that_is_not_a_vmcdp_result(tiny, tmp_path):
    out = tmp_path / "U"
    (out / "cells").mkdir(parents=True)
    (out / "cells" / "thesis_data.txt").write_text("precious\n")
    (out / "manifest.json").write_text('{"name":"my web app"}\n')
    (out / "sweep.csv").write_text("a,b\n")
    result = _sweep(tiny, "--grid", "pcp.nodes=[5]", "--workers", 1, "--out", out, "--overwrite")
    _one_line_exit_2(result, "is not a vmcdp result directory")
    assert (out / "cells" / "thesis_data.txt").read_text() == "precious\n"
    assert (out / "manifest.json").read_text() == '{"name":"my web app"}\n' and (out / "sweep.csv").read_text() == "a,b\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["U", "tiny.yaml"]  # no lock or staging left behind


# ------------------------------------------------------------ item 5: one driver per sweep directory
def test_a_second_driver_on_the_same_out_is_refused_and_writes_nothing(tiny, tmp_path):
    out = tmp_path / "S"
    holder = OutputDirectory(out, overwrite=True)
    holder.claim()  # what a running `vmcdp sweep ... --out S` holds
    try:
        result = _sweep(tiny, "--grid", "pcp.nodes=[5]", "--workers", 1, "--out", out)
    finally:
        holder.release()
    _one_line_exit_2(result, "another vmcdp process is writing to")
    assert not out.exists()


# ------------------------------------------------------------ item 13: what counts as a complete cell
def _cell_dir(root: Path, status="complete", methods=("id-vmc-vi",), cell_id="c0000", config="a: 1\n",
              summary_status="complete") -> Path:  # fmt: skip
    d = root / cell_id
    d.mkdir(parents=True)
    (d / "manifest.json").write_text(json.dumps({"vmcdp_result": "run", "status": status, "methods": list(methods),
                                                 "sweep_cell": {"id": cell_id}, "executor": "tcp://w:1"}))  # fmt: skip
    (d / "config.yaml").write_text(config)
    (d / "summary.csv").write_text("method,status\n" + "".join(f"{m},{summary_status}\n" for m in methods))
    return d


CELL = Cell("c0000", {}, None, {}, "a: 1\n")


@pytest.mark.parametrize(
    "change, complete",
    [
        ({}, True),
        ({"status": "failed"}, False),
        ({"status": "interrupted"}, False),
        ({"status": "running"}, False),
        ({"methods": ("id-vi",)}, False),
        ({"cell_id": "c0001"}, False),
        ({"config": "a: 2\n"}, False),
        ({"summary_status": "failed"}, False),
    ],
    ids=["complete", "failed", "interrupted", "running", "other methods", "another cell", "another config",
         "summary says failed"],  # fmt: skip
)
def test_a_cell_is_complete_only_when_its_manifest_and_files_say_so(tmp_path, change, complete):
    d = _cell_dir(tmp_path, **change)
    if change.get("cell_id"):  # the directory of c0000 holds c0001's manifest
        d = d.rename(tmp_path / "c0000")
    assert cell_is_complete(CELL, d, ["id-vmc-vi"]) is complete


def test_a_cell_without_its_summary_is_not_complete(tmp_path):
    d = _cell_dir(tmp_path)
    (d / "summary.csv").unlink()
    assert not cell_is_complete(CELL, d, ["id-vmc-vi"])


def test_the_files_decide_a_cells_row_and_executor(tmp_path):
    d = _cell_dir(tmp_path)
    # the task died after the cell was written (a worker lost): the cell is complete, by the worker on disk
    assert cell_state(CELL, d, ["id-vmc-vi"], {"status": "failed", "reason": "KilledWorker"}) == ("complete", "", "tcp://w:1")
    failed = _cell_dir(tmp_path / "f", status="failed")
    state = cell_state(CELL, failed, ["id-vmc-vi"], {"status": "complete", "executor": "tcp://other:2"})
    assert state[0] == "failed"  # a task saying complete does not make failed files complete


def test_resume_retries_failed_cells_and_skips_complete_ones(tiny, tmp_path):
    """End to end: a resume reruns the failed cell only (a planted `failed counts as complete` fails here)."""
    out = tmp_path / "rs"
    args = [tiny, "--grid", "adaptation.step_size=[1e-3, 1e3]", "--set", "adaptation.max_consecutive_rejections=1",
            "--workers", 1, "--out", out]  # fmt: skip
    first = _sweep(*args)
    assert first.exit_code == 0, first.output
    assert json.loads((out / "cells" / "c0001" / "manifest.json").read_text())["status"] == "failed"
    again = _sweep(*args)
    assert again.exit_code == 0, again.output
    assert "1 run, 1 already complete, 1 failed" in again.output
    sweep = json.loads((out / "manifest.json").read_text())
    assert sweep["cells"]["skipped"] == 1 and sweep["cells"]["failed"] == 1 and sweep["status"] == "failed"


# ------------------------------------------------------------ item 6: an orphan of a killed driver
def test_a_cell_held_by_an_orphan_task_is_waited_for_and_not_recomputed(tiny, tmp_path):
    """An earlier driver's task still runs cell c0000 when a resumed driver submits it again: the new task
    waits for the cell, finds it complete and reports the orphan's worker as its executor."""
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config
    from vmcdp_cli.experiment.runner import run_experiment

    definition = define_sweep(str(tiny), grid=["pcp.nodes=[5]"])
    (cell,) = prepare_cells(definition)
    cells = tmp_path / "cells"
    cells.mkdir()
    cell_dir = cells / cell.id
    info = {"id": cell.id, "sample": None, "params": cell.params}
    orphan_holds = threading.Event()

    def orphan():
        claim = FileLock(cells / f".{cell.id}.vmcdp-cell-lock")
        claim.acquire(block=True)
        orphan_holds.set()
        try:
            time.sleep(0.5)
            run_experiment(build_scenario(parse_config(cell.data)), definition.methods, cell_dir, overwrite=True,
                           manifest_extra={"sweep_cell": info, "executor": "tcp://orphan:1"})  # fmt: skip
        finally:
            claim.release()

    thread = threading.Thread(target=orphan)
    thread.start()
    orphan_holds.wait(10)
    result = run_cell(cell.data, definition.methods, str(cell_dir), info, "tcp://resumed:2", [], "tiny.yaml",
                      cell.config_text)  # fmt: skip
    thread.join(60)
    assert result == {"status": "complete", "reason": "", "executor": "tcp://orphan:1", "reused": True}
    assert json.loads((cell_dir / "manifest.json").read_text())["executor"] == "tcp://orphan:1"
    assert not list(cells.glob(".*"))  # claim and run locks released, nothing hidden left


def test_a_cell_already_complete_on_disk_is_not_run_again(tiny, tmp_path, monkeypatch):
    """What a task re-run after its worker died finds: the cell written; it is reported, not recomputed."""
    import vmcdp_cli.experiment.runner

    definition = define_sweep(str(tiny), grid=["pcp.nodes=[5]"])
    out = tmp_path / "once"
    assert run_sweep(definition, out, workers=1).status == "complete"
    (cell,) = prepare_cells(definition)
    manifest = json.loads((out / "cells" / cell.id / "manifest.json").read_text())
    monkeypatch.setattr(vmcdp_cli.experiment.runner, "run_experiment", lambda *a, **k: pytest.fail("recomputed"))
    info = {"id": cell.id, "sample": None, "params": cell.params}
    result = run_cell(cell.data, definition.methods, str(out / "cells" / cell.id), info, None, [], "x", cell.config_text)
    assert result["reused"] and result["executor"] == manifest["executor"] == "local"


# ------------------------------------------------------------ items 3, 4, 7, 10: refused before anything is written
@pytest.mark.parametrize(
    "extra, expected",
    [
        (["--scheduler", "ucx://127.0.0.1:1"], "--scheduler: ucx://127.0.0.1:1: the scheme ucx:// is not supported"),
        (["--scheduler", "tls://127.0.0.1:28786"], "tls:// needs the Dask config's distributed.comm.tls"),
        (["--scheduler", "tcp://127.0.0.1"], "is not an address of the form tcp://host:port"),
        (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler: cannot connect to tcp://127.0.0.1:1"),
        (["--seed", "-5"], "--seed: -5: must be >= 0"),
        (["--grid", "pcp.nodes=[9]"], "--grid: pcp.nodes is given twice"),
    ],
    ids=["ucx", "tls without config", "no port", "unreachable", "negative seed", "repeated grid key"],
)
def test_scheduler_and_seed_problems_are_one_line_exit_2_and_write_nothing(tiny, tmp_path, extra, expected):
    out = tmp_path / "nothing"
    result = _sweep(tiny, "--grid", "pcp.nodes=[5]", *extra, "--out", out)
    _one_line_exit_2(result, expected)
    assert len([ln for ln in result.output.splitlines() if ln.strip()]) == 1, result.output
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


def test_a_huge_grid_is_refused_before_any_cell_is_built(tiny, tmp_path, monkeypatch):
    import vmcdp_cli.experiment.sweep.definition as sd

    def no_product(*_args):  # the product of 10^9 cells would fill the memory: it must never be formed
        raise AssertionError("the grid's product was formed before the cell count was checked")

    monkeypatch.setattr(sd.itertools, "product", no_product)
    values = "[" + ", ".join(str(0.001 * (i + 1)) for i in range(1000)) + "]"
    keys = ["adaptation.step_size", "simulation.horizon", "pcp.v_max"]
    grid = [a for k in keys for a in ("--grid", f"{k}={values}")]
    result = _sweep(tiny, *grid, "--out", tmp_path / "huge")
    _one_line_exit_2(result, "--max-cells: the sweep has 1000000000 cells (1000 x 1000 x 1000)")
    assert "pass --max-cells 1000000000" in result.output and not (tmp_path / "huge").exists()
    result = _sweep(tiny, "--grid", "pcp.nodes=[5, 9, 11]", "--max-cells", 2, "--out", tmp_path / "h2")
    _one_line_exit_2(result, "the sweep has 3 cells (3), more than the limit of 2")


def test_cells_that_share_a_config_are_validated_once(tiny, monkeypatch):
    import vmcdp_cli.experiment.sweep.definition as sd

    calls = []
    real = sd.check_and_build
    monkeypatch.setattr(sd, "check_and_build", lambda spec: calls.append(1) or real(spec))
    cells = prepare_cells(define_sweep(str(tiny), grid=["pcp.nodes=[5, 5, 9, 5]"]))
    assert len(cells) == 4 and len(calls) == 2  # two distinct configs
    assert cells[0].config_text == cells[1].config_text != cells[2].config_text


@pytest.mark.parametrize("kind", ["symlink to a directory", "under a file"])
def test_sweep_refuses_the_out_paths_run_refuses(tiny, tmp_path, kind):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    (tmp_path / "afile").write_text("x")
    out, expected = {"symlink to a directory": (tmp_path / "link", "symbolic link"),
                     "under a file": (tmp_path / "afile" / "sub", "is not a directory")}[kind]  # fmt: skip
    result = _sweep(tiny, "--grid", "pcp.nodes=[5]", "--workers", 1, "--out", out)
    _one_line_exit_2(result, expected)
    assert not list((tmp_path / "real").iterdir())


def test_an_interrupted_sweep_names_the_signal(tiny, tmp_path):
    from vmcdp_cli.signals import Interrupted

    definition = define_sweep(str(tiny), grid=["pcp.nodes=[5]"])

    def sigterm(counts):
        raise Interrupted(signal.SIGTERM)

    with pytest.raises(KeyboardInterrupt):
        run_sweep(definition, tmp_path / "t", workers=1, progress=sigterm)
    manifest = json.loads((tmp_path / "t" / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["signal"] == "SIGTERM"
    assert manifest["error"] == "interrupted by SIGTERM"
    assert pd.read_csv(tmp_path / "t" / "sweep.csv")["status"].tolist() == ["not run"]
