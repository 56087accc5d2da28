"""Start-up of whole commands (issue 17's benchmark): ``vmcdp bench --startup``, and what a run imports.

Kind: property tests on real subprocesses. The bench's timings are recorded, never asserted; what
is checked is what they must satisfy whatever the machine: every row present, the planning time
inside the wall time, the cache the same size after the warm run as after the cold one, and the
user's cache left alone. Separately, a run of a built-in system must not import sympy or CasADi
(each costs about a third of a second of start-up; only expression systems, LQR and NMPC use them).
"""

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app

ROOT = Path(__file__).resolve().parents[1]


def test_bench_startup_times_a_cold_and_a_warm_run_in_a_private_cache(tmp_path, monkeypatch):
    user_cache = tmp_path / "user-cache"
    monkeypatch.setenv("VMCDP_CACHE_DIR", str(user_cache))
    out = tmp_path / "startup"
    result = CliRunner().invoke(app, ["bench", str(ROOT / "configs" / "uav.yaml"), "--startup", "-m", "id-vmc-vi",
                                      "--set", "simulation.horizon=0.2", "--set", "simulation.target_tol=3.5",  # ends reached
                                      "--repeat", "1", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "startup.csv")
    assert rows["phase"].tolist() == ["cold", "warm", "vmcdp --help", "vmcdp --help", "vmcdp --help"]
    runs = rows[rows["phase"] != "vmcdp --help"]
    assert (runs["planning_s"] > 0).all() and (runs["planning_s"] < runs["wall_s"]).all()
    assert (rows["overhead_s"] == rows["wall_s"] - rows["planning_s"]).all()
    assert runs["status"].tolist() == ["id-vmc-vi: complete", "id-vmc-vi: complete"]
    assert runs["cache_files"].iloc[0] > 0
    assert runs["cache_files"].iloc[1] == runs["cache_files"].iloc[0]  # the warm run adds nothing
    assert runs["cache_bytes"].iloc[1] == runs["cache_bytes"].iloc[0]
    assert not user_cache.exists()  # the runs used their own cache, not the user's
    text = (out / "startup.md").read_text(encoding="utf-8")
    assert "Warm run (median)" in text and "| cold | 0 |" in text
    again = CliRunner().invoke(app, ["bench", str(ROOT / "configs" / "uav.yaml"), "--startup", "--scaling"])
    assert again.exit_code == 2 and "--startup" in again.output


def test_a_run_of_a_builtin_system_imports_neither_sympy_nor_casadi(tmp_path):
    probe = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from vmcdp_cli.cli.app import app\n"
        f"r = CliRunner().invoke(app, ['run', {str(ROOT / 'configs' / 'skid_steer.yaml')!r}, '--set',"
        f" 'simulation.horizon=0.3', '--out', {str(tmp_path / 'run')!r}])\n"
        "assert r.exit_code in (0, 1), r.output\n"  # 0.3 s does not reach the command: not_reached exits 1
        "print(sorted(m for m in ('sympy', 'casadi') if m in sys.modules))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_a_run_that_ends_not_reached_is_timed_and_keeps_its_status(tmp_path, monkeypatch):
    """0.2 s of Example 1 cannot reach the command: the run exits 1 with ``not_reached``, but its loop ran every
    step, so the bench keeps its timing and says so in the status column (a failed run would stop the bench)."""
    monkeypatch.setenv("VMCDP_CACHE_DIR", str(tmp_path / "user-cache"))
    out = tmp_path / "startup"
    result = CliRunner().invoke(app, ["bench", str(ROOT / "configs" / "uav.yaml"), "--startup", "-m", "id-vmc-vi",
                                      "--set", "simulation.horizon=0.2", "--repeat", "1", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "startup.csv")
    runs = rows[rows["phase"] != "vmcdp --help"]
    assert runs["status"].tolist() == ["id-vmc-vi: not_reached", "id-vmc-vi: not_reached"]
    assert (runs["planning_s"] > 0).all()
    assert "| run status |" in (out / "startup.md").read_text(encoding="utf-8")
