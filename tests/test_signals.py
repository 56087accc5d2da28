"""Subprocess tests of what the README promises about interruptions and concurrent writers (issue 18 items 2-4).

Four real ``vmcdp run`` processes are started at once on a tiny problem with a long
horizon (ID-VMC-VI on the numpy backend, so that no process waits for JIT
compilation); once each has written rows into its staging directory, one gets a
burst of 40 SIGINTs 0.5 ms apart, one SIGTERM (and, while it runs, a second writer
on its ``--out``), one three SIGHUPs, and one ``kill -9`` while it replaces a
complete run.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app

from .conftest import ROOT, SMOKE_TARGET_TOL, coarse_uav

SIGNALS = {"SIGINT": (signal.SIGINT, 40), "SIGTERM": (signal.SIGTERM, 1), "SIGHUP": (signal.SIGHUP, 3)}


def _start(cfg: Path, out: Path, *extra: str) -> subprocess.Popen:
    """``vmcdp run`` in a subprocess; its output goes to files (a full pipe would block it)."""
    env = os.environ | {"PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "vmcdp_cli.cli.app", "run", str(cfg), "-m", "id-vmc-vi", "--out", str(out), *extra]
    log = out.parent / f"{out.name}-{len(list(out.parent.glob(out.name + '-*.log')))}"
    proc = subprocess.Popen(
        cmd, stdout=open(f"{log}.out.log", "w"), stderr=open(f"{log}.err.log", "w"), env=env, cwd=out.parent
    )
    proc.logs = (Path(f"{log}.out.log"), Path(f"{log}.err.log"))
    return proc


def _finish(proc: subprocess.Popen, timeout: float = 120.0) -> dict:
    proc.wait(timeout=timeout)
    return {"rc": proc.returncode, "stdout": proc.logs[0].read_text(), "stderr": proc.logs[1].read_text()}


def _staged_rows(out: Path) -> int:
    for stage in out.parent.glob(f".{out.name}.vmcdp-tmp-*"):
        path = stage / "trajectory.csv"
        if path.is_file():
            return max(0, len(path.read_text().splitlines()) - 1)
    return 0


def _wait_for_rows(procs: dict[str, tuple[subprocess.Popen, Path]], rows: int = 3, timeout: float = 240.0):
    """Block until every process has staged ``rows`` rows (fail if one exits first)."""
    pending = dict(procs)
    deadline = time.monotonic() + timeout
    ready = []
    while pending and time.monotonic() < deadline:
        for name, (proc, out) in list(pending.items()):
            assert proc.poll() is None, f"{name} ended early: {_finish(proc)}"
            if _staged_rows(out) >= rows:
                ready.append(name)
                yield name
                del pending[name]
        time.sleep(0.05)
    assert not pending, f"no rows from {sorted(pending)} within {timeout} s"


def _tiny(horizon: float) -> dict:
    data = coarse_uav(nodes=5, action_nodes=5, horizon=horizon, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL)
    data["solver"]["backend"] = "numpy"
    return data


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    root = tmp_path_factory.mktemp("signals")
    cfg = root / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(horizon=5000.0)))
    previous = root / "K"
    short = root / "short.yaml"
    short.write_text(yaml.safe_dump(_tiny(horizon=0.3)))
    assert CliRunner().invoke(app, ["run", str(short), "--out", str(previous)]).exit_code == 0
    before = (previous / "manifest.json").read_bytes()

    procs = {name: (_start(cfg, root / name), root / name) for name in SIGNALS}
    procs["SIGKILL"] = (_start(cfg, previous, "--overwrite"), previous)
    results: dict[str, dict] = {}
    for name in _wait_for_rows(procs):
        proc, out = procs[name]
        if name == "SIGKILL":
            proc.kill()
            proc.wait(timeout=60)
            results[name] = {"rc": proc.returncode, "before": before}
            continue
        if name == "SIGTERM":  # a second writer while the first one holds --out
            results["second"] = _finish(_start(cfg, out, "--overwrite"))
        signum, burst = SIGNALS[name]
        for _ in range(burst):
            proc.send_signal(signum)
            time.sleep(0.0005)
        results[name] = _finish(proc)
    return root, results


@pytest.mark.parametrize("name", sorted(SIGNALS))
def test_a_signal_ends_the_run_cleanly_and_keeps_the_rows(name, outcomes):
    root, results = outcomes
    r = results[name]
    signum = SIGNALS[name][0]
    assert r["rc"] == 128 + signum, r
    assert "Traceback" not in r["stderr"] and f"interrupted by {name}" in r["stderr"]
    out = root / name
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["signal"] == name
    assert manifest["method_status"] == {"id-vmc-vi": "interrupted"}
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 3 and [int(r["step"]) for r in rows] == list(range(len(rows)))
    with (out / "summary.csv").open() as fh:
        summary = list(csv.DictReader(fh))
    assert [(s["method"], s["status"], int(s["steps"])) for s in summary] == [("id-vmc-vi", "interrupted", len(rows))]
    assert not list(root.glob(f".{name}.vmcdp-*"))  # staging published, lock released


def test_a_second_writer_on_a_running_out_is_refused(outcomes):
    _, results = outcomes
    r = results["second"]
    assert r["rc"] == 2, r
    assert "another vmcdp process is writing to" in r["stderr"] and "Traceback" not in r["stderr"]


def test_kill_9_leaves_the_previous_results_readable(outcomes):
    root, results = outcomes
    assert results["SIGKILL"]["rc"] == -signal.SIGKILL
    previous = root / "K"
    assert (previous / "manifest.json").read_bytes() == results["SIGKILL"]["before"]
    assert json.loads((previous / "manifest.json").read_text())["status"] == "complete"
    stages = list(root.glob(".K.vmcdp-tmp-*"))
    assert len(stages) == 1 and json.loads((stages[0] / "manifest.json").read_text())["status"] == "running"
    # the dead writer's lock died with it: a new writer may replace K
    short = root / "short.yaml"
    assert CliRunner().invoke(app, ["run", str(short), "--out", str(previous), "--overwrite"]).exit_code == 0


def test_an_interruption_inside_a_compiled_kernel_is_still_an_interruption(tmp_path, monkeypatch):
    """numba reports a signal raised during a kernel as SystemError(cause=Interrupted): still exit 128 + N."""
    import vmcdp_cli.experiment.runner as runner_module
    from vmcdp_cli.signals import Interrupted

    def kernel_interrupted(scenario, method, write_row, on_step=None):
        try:
            raise Interrupted(signal.SIGTERM)
        except Interrupted as exc:
            raise SystemError("CPUDispatcher(<function kernel>) returned a result with an exception set") from exc

    monkeypatch.setattr(runner_module, "simulate", kernel_interrupted)
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(horizon=0.3)))
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", str(cfg), "--out", str(out)])
    assert result.exit_code == 128 + signal.SIGTERM, result.output
    assert "interrupted by SIGTERM" in result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert (manifest["status"], manifest["signal"]) == ("interrupted", "SIGTERM")


# ------------------------------------------------------------------ the row-and-count critical section
def test_a_signal_inside_a_deferred_block_is_raised_when_the_block_ends():
    from vmcdp_cli.signals import Interrupted, deferred, interruptible

    reached = []
    with pytest.raises(Interrupted) as info:
        with interruptible():
            with deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler has run by now; the block must go on
                reached.append("end of block")
    assert reached == ["end of block"] and info.value.signal_name == "SIGTERM"


def test_a_signal_right_after_a_row_is_written_still_counts_that_row(tmp_path, monkeypatch):
    """The CI race of issue 18: a signal between writing a row and counting it left the
    summary one step short of trajectory.csv. The signal is sent from inside the row write."""
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config
    from vmcdp_cli.store.results import CsvAppender
    from vmcdp_cli.experiment.runner import run_experiment
    from vmcdp_cli.signals import Interrupted, interruptible

    data = coarse_uav(horizon=1.0, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL)
    data.setdefault("solver", {})["backend"] = "numpy"
    scenario = build_scenario(parse_config(data))
    original = CsvAppender.write
    calls = []

    def write_then_signal(self, row):
        original(self, row)
        calls.append(1)
        if len(calls) == 4:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(CsvAppender, "write", write_then_signal)
    with pytest.raises(Interrupted):
        with interruptible():
            run_experiment(scenario, ["id-vmc-vi"], tmp_path / "run")
    with (tmp_path / "run" / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    with (tmp_path / "run" / "summary.csv").open() as fh:
        summary = list(csv.DictReader(fh))
    assert len(rows) == 4
    assert [(s["status"], int(s["steps"])) for s in summary] == [("interrupted", 4)]


# ------------------------------------------------------------------ outside the command's own handling
def _handler_installed(pid: int) -> bool:
    """vmcdp's start-up handler is in place: the process catches SIGTERM (Python alone catches only SIGINT)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
    return bool(caught >> (signal.SIGTERM - 1) & 1)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads the signal mask from /proc")
@pytest.mark.parametrize("name, after", [("SIGINT", 0.0), ("SIGINT", 0.15), ("SIGTERM", 0.05)])
def test_a_signal_while_vmcdp_starts_exits_128_plus_n_with_one_line(name, after, tmp_path):
    """Start-up (numpy, numba, pandas, pydantic: most of a second) used to die with a KeyboardInterrupt
    traceback and -2. The signal is sent as soon as vmcdp's handler is in place (the first line of
    vmcdp_cli/__init__.py; only Python's own start-up comes before it), or ``after`` seconds later, still
    inside the imports. A loaded machine only makes the imports slower; should the signal still land after
    start-up (the run already writing), that attempt says nothing about start-up and is retried."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(horizon=0.3)))
    env = os.environ | {"PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    signum = getattr(signal, name)
    for attempt in range(4):
        out = tmp_path / f"run{attempt}"
        proc = subprocess.Popen([sys.executable, "-m", "vmcdp_cli", "run", str(cfg), "--out", str(out)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path, text=True)  # fmt: skip
        deadline = time.monotonic() + 60
        while not _handler_installed(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.001)
        assert proc.poll() is None, "vmcdp ended before its start-up handler was seen"
        time.sleep(after)
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=120)
        assert "Traceback" not in stderr, stderr
        if list(tmp_path.glob(f"*run{attempt}*")):  # the run had begun writing: not a start-up case, retry
            continue
        assert proc.returncode == 128 + signum, (proc.returncode, stderr)
        assert stderr.strip() == f"interrupted by {name}" and stdout == ""
        return
    pytest.fail("the signal never landed during start-up in 4 attempts")


LATE = """
import atexit, os, signal, sys
import vmcdp_cli.cli.app as cli, vmcdp_cli.store.outdir as outdir, vmcdp_cli.signals as signals
signals.install_startup_handler()  # what vmcdp_cli/__init__.py does for the vmcdp command
where, sig = sys.argv[1], getattr(signal, sys.argv[2])
kill = lambda: os.kill(os.getpid(), sig)
if where == "published":  # right after the rename, still inside run_experiment and _exit_codes
    publish = outdir.OutputDirectory.publish
    outdir.OutputDirectory.publish = lambda self: (publish(self), kill())[0]
elif where == "printing":
    summary = cli._print_summary
    cli._print_summary = lambda rows: (kill(), summary(rows))[1]
else:  # "shutdown": while the interpreter exits
    atexit.register(kill)
sys.argv = ["vmcdp", *sys.argv[3:]]
cli.main()
"""


@pytest.mark.parametrize(
    "where, name", [("published", "SIGINT"), ("published", "SIGTERM"), ("printing", "SIGINT"), ("shutdown", "SIGINT"),
                    ("shutdown", "SIGTERM")],
)  # fmt: skip
def test_a_signal_after_the_results_are_published_changes_nothing(where, name, tmp_path):
    """After publishing, a signal used to give 130/143 with "partial results kept" beside a manifest saying
    complete (or -2/-15 at shutdown, with a traceback for SIGINT). Now the run ends 0, as complete as it is."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(horizon=0.3)))
    out = tmp_path / "run"
    env = os.environ | {"PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", LATE, where, name, "run", str(cfg), "--out", str(out)], env=env,
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc
    assert "Traceback" not in proc.stderr and "interrupted" not in proc.stderr and "partial" not in proc.stderr
    assert f"results written to {out}" in proc.stdout
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"


def test_publishing_a_run_inside_a_compare_does_not_settle_the_compare(tmp_path):
    """Only the command's own (outermost) directory settles it: a signal after compare's inner run is
    published still interrupts the compare, which is marked interrupted."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(horizon=0.3)))
    out = tmp_path / "C"
    env = os.environ | {"PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    args = ["compare", str(cfg), "--methods", "id-vmc-vi", "--out", str(out)]
    proc = subprocess.run([sys.executable, "-c", LATE, "published", "SIGINT", *args], env=env, capture_output=True,
                          text=True, timeout=120, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 130 and "interrupted by SIGINT" in proc.stderr, proc
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"
