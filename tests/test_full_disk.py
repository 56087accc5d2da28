"""A full disk destroys nothing (issue 26 items 2, 8, 10): a write that fails publishes nothing, keeps the
previous result, releases the lock, points at the partial files, and the next run cleans them up.

Each case runs twice: with writes made to fail at the points a full disk makes them fail
(monkeypatched ``ENOSPC``, always run), and on a real 2 MiB tmpfs filled to a few free pages (run
where this process may mount one, skipped elsewhere)."""

from __future__ import annotations

import errno
import subprocess
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.store.results import CsvAppender

from .conftest import SMOKE_TARGET_TOL, coarse_uav

runner = CliRunner()


def _enospc(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.fixture
def tiny(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL)))
    return path


def _files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def _hidden(parent: Path, name: str, kind: str) -> list[Path]:
    return sorted(parent.glob(f".{name}.vmcdp-{kind}*"))


def _fail_after(monkeypatch, rows: int) -> None:
    """trajectory.csv rows after the first ``rows`` fail as on a full disk."""
    original = CsvAppender.write
    count = [0]

    def write(self, row):
        count[0] += 1
        if count[0] > rows:
            _enospc()
        original(self, row)

    monkeypatch.setattr(CsvAppender, "write", write)


def _run(config, out, *extra):
    return runner.invoke(app, ["run", str(config), "--out", str(out), *extra])


def test_overwrite_on_a_full_disk_keeps_the_previous_result(tiny, tmp_path, monkeypatch):
    out = tmp_path / "R"
    assert _run(tiny, out).exit_code == 0
    before = _files(out)
    _fail_after(monkeypatch, rows=2)
    result = _run(tiny, out, "--overwrite")
    assert result.exit_code == 1, result.output
    assert "No space left on device" in result.output and "Traceback" not in result.output
    assert f"{out} keeps its previous results" in result.output
    assert _files(out) == before  # the complete result is untouched
    assert not _hidden(tmp_path, "R", "lock")
    (kept,) = _hidden(tmp_path, "R", "tmp-")
    assert f"partial results kept in {kept}" in result.output
    assert '"status": "failed"' in (kept / "manifest.json").read_text()
    monkeypatch.undo()
    again = _run(tiny, out, "--overwrite")  # the next writer removes the partial directory and says so
    assert again.exit_code == 0, again.output
    assert f"warning: removed {kept}" in again.output and not kept.exists()
    assert not _hidden(tmp_path, "R", "tmp-") and not _hidden(tmp_path, "R", "lock")


def test_a_full_disk_while_the_files_are_closed_points_at_the_partial_results(tiny, tmp_path, monkeypatch):
    out = tmp_path / "F"
    monkeypatch.setattr(CsvAppender, "close", lambda self: (self._fh.close(), _enospc()))
    result = _run(tiny, out)
    assert result.exit_code == 1, result.output
    assert "No space left on device" in result.output and f"{out} was not created" in result.output
    assert not out.exists() and not _hidden(tmp_path, "F", "lock")  # the lock is released
    (kept,) = _hidden(tmp_path, "F", "tmp-")
    assert f"partial results kept in {kept}" in result.output


# ------------------------------------------------------------------ a real full disk
@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB tmpfs mounted under tmp_path (skipped where mounting is not permitted)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True,
                              timeout=20, check=False)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        done = None
    if done is None or done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (the monkeypatched cases above cover the same points)")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=20, check=False)


def _fill(disk: Path, leave_pages: int) -> None:
    """Fill ``disk`` until writes fail, then free ``leave_pages`` 4 KiB pages."""
    filler = disk / "filler"
    with filler.open("wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError:
            pass
    with filler.open("r+b") as fh:
        fh.truncate(max(0, filler.stat().st_size - 4096 * leave_pages))


def test_on_a_real_full_disk_overwrite_never_loses_the_complete_result(tiny, small_disk):
    out = small_disk / "R"
    assert _run(tiny, out).exit_code == 0
    before = _files(out)
    outcomes = set()
    for pages in range(0, 5):
        _fill(small_disk, pages)
        result = _run(tiny, out, "--overwrite")
        (small_disk / "filler").unlink()
        assert "Traceback" not in result.output, result.output
        assert not _hidden(small_disk, "R", "lock"), pages
        outcomes.add(result.exit_code)
        if result.exit_code == 0:  # it fitted: the new result is complete
            assert '"status": "complete"' in (out / "manifest.json").read_text()
            before = _files(out)
        else:
            assert result.exit_code in (1, 2), result.output
            assert _files(out) == before, f"{pages} free pages: the previous result changed"
    assert 1 in outcomes  # at least one amount of free space ran out in the middle of the run


# ------------------------------------------------------------------ item 10: plot, reads, unwritable parents
def test_plot_on_a_full_disk_leaves_no_empty_figure(tiny, tmp_path, monkeypatch):
    import matplotlib.figure

    out = tmp_path / "P"
    assert _run(tiny, out).exit_code == 0
    assert runner.invoke(app, ["plot", str(out)]).exit_code == 0
    before = _files(out / "plots")
    real = matplotlib.figure.Figure.savefig

    def half_then_full(self, fname, *args, **kwargs):  # the disk fills while the second figure is written
        if "controls" in str(Path(fname).name):
            Path(fname).write_bytes(b"")
            _enospc()
        return real(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", half_then_full)
    result = runner.invoke(app, ["plot", str(out)])
    assert result.exit_code == 1 and "No space left on device" in result.output and "Traceback" not in result.output
    after = _files(out / "plots")
    assert after.keys() == before.keys() and all(after.values())  # no 0-byte figure, no temporary file left
    assert after["fig2_controls.png"] == before["fig2_controls.png"]


def test_a_sparse_input_file_is_refused_without_reading_it_into_memory(tiny, tmp_path):
    import resource

    out = tmp_path / "S"
    assert _run(tiny, out).exit_code == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0] + "\n"
    with (out / "trajectory.csv").open("w") as fh:
        fh.write(header)
        fh.truncate(2**30)  # 1 GiB, all holes: reads as NUL bytes
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB
    result = runner.invoke(app, ["plot", str(out)])
    assert result.exit_code == 2 and "trajectory.csv: is not a text file (a NUL byte at offset" in result.output
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak
    assert grown < 200 * 1024, f"the peak memory grew by {grown} KiB reading a refused file"


def test_an_unwritable_parent_is_exit_2_for_run_and_sweep(tiny, tmp_path, monkeypatch):
    """A parent where nothing can be created: `run` and `sweep` both exit 2 naming --out (the lock is the first write)."""
    import os as _os

    import vmcdp_cli.store.outdir as outdir

    parent = tmp_path / "ro"
    parent.mkdir()
    real_open = _os.open

    def refuse(path, *args, **kwargs):
        if str(path).startswith(str(parent)):
            raise PermissionError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(outdir.os, "open", refuse)
    for args in (["run", str(tiny)], ["sweep", str(tiny), "--grid", "pcp.nodes=[5]", "--workers", "1"]):
        result = runner.invoke(app, [*args, "--out", str(parent / "x")])
        assert result.exit_code == 2, result.output
        assert "--out: cannot write" in result.output and "Read-only file system" in result.output
        assert not list(parent.iterdir())
