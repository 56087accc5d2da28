"""Whole-command wall times: ``vmcdp run`` with an empty JIT cache (cold), then with the cache it left (warm).

``vmcdp bench CONFIG --startup`` runs, each in a fresh process with its own private cache
directory (``VMCDP_CACHE_DIR``, so the user's cache is neither used nor touched):

1. ``vmcdp run CONFIG ...`` once into the empty cache: the cold run, which compiles every kernel;
2. the same command ``repeat`` times more: the warm runs, which must only load;
3. ``vmcdp --help`` three times: the start-up (interpreter, imports, CLI) that every command pays.

Each row records the wall time (``time.perf_counter`` around the subprocess), the planning time
the run itself measured (the sum over its methods of ``plan_s_mean x timed_steps`` from its
``summary.csv``), the methods' statuses from its ``manifest.json``, and the files and bytes in the cache afterwards (a bounded cache does not grow
after the cold run). ``overhead_s`` is wall time minus planning time: start-up, loading or
compiling kernels, the untimed memory-trace call of step 0, and writing results. The runs' own
directories and the cache are temporary and removed.

A run that exits 1 because a method ran its closed loop to the end without reaching the command
(``not_reached``) or crossing a constraint (``constraint_violated``) still measured what this bench
measures, and is kept with its status; one that failed or was interrupted stops the bench.

Rows of ``startup.csv`` (:data:`STARTUP_MD_COLUMNS` for ``startup.md``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from vmcdp_cli.errors import SimulationError

#: Columns of ``startup.md`` (from startup.csv).
STARTUP_MD_COLUMNS = (
    ("phase", "phase", "text"),
    ("run", "run", "count"),
    ("run status", "status", "text"),
    ("wall", "wall_s", "seconds"),
    ("planning (timed by the run)", "planning_s", "seconds"),
    ("wall minus planning", "overhead_s", "seconds"),
    ("cache files", "cache_files", "count"),
    ("cache bytes", "cache_bytes", "bytes"),
)

HELP_RUNS = 3


def _cache_size(cache: Path) -> tuple[int, int]:
    files = [p for p in cache.rglob("*") if p.is_file()] if cache.exists() else []
    return len(files), sum(p.stat().st_size for p in files)


def _timed(command: list[str], env: dict) -> tuple[float, subprocess.CompletedProcess]:
    start = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    return time.perf_counter() - start, done


def _run_status(run_dir: Path) -> str | None:
    """The methods' statuses of a finished run (``"id-vmc-vi: not_reached"``), or None if one did not run to the end.

    A closed loop that ran all its steps (a status in ``RAN_TO_THE_END``, the statuses ``vmcdp compare``
    tabulates) measured what this bench measures, whether or not it reached the command.
    """
    from vmcdp_cli.experiment.simulate import RAN_TO_THE_END

    try:
        manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    statuses = manifest.get("method_status") or {}
    if not statuses or any(status not in RAN_TO_THE_END for status in statuses.values()):
        return None
    return ", ".join(f"{method}: {status}" for method, status in statuses.items())


def _planning_seconds(run_dir: Path) -> float:
    summary = pd.read_csv(run_dir / "summary.csv")
    return float((summary["plan_s_mean"] * summary["timed_steps"]).sum())


def startup_rows(config: str, methods: list[str], overrides: list[str], repeat: int) -> list[dict]:
    """Time one cold and ``repeat`` warm ``vmcdp run`` commands and ``vmcdp --help``; returns startup.csv's rows.

    Parameters
    ----------
    config : str
        The config, as given to ``vmcdp run``.
    methods : list of str
        ``-m`` options of the runs (empty: the config's own methods).
    overrides : list of str
        ``--set`` options of the runs.
    repeat : int
        Warm runs after the cold one.

    Raises
    ------
    SimulationError
        A timed ``vmcdp --help`` did not exit 0, or a timed run failed or was interrupted (its
        stderr's last lines are in the message).
    """
    base = [sys.executable, "-m", "vmcdp_cli"]
    options = [a for m in methods for a in ("-m", m)] + [a for s in overrides for a in ("--set", s)]
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="vmcdp-startup-") as scratch:
        cache = Path(scratch) / "cache"
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env["VMCDP_CACHE_DIR"] = str(cache)
        for i in range(1 + repeat):
            out = Path(scratch) / f"run{i}"
            wall, done = _timed([*base, "run", config, *options, "--out", str(out)], env)
            status = _run_status(out)
            if done.returncode != 0 and (done.returncode != 1 or status is None):
                tail = "\n".join(done.stderr.strip().splitlines()[-5:])
                raise SimulationError(f"--startup: vmcdp run exited {done.returncode}: {tail}")
            planning = _planning_seconds(out)
            files, size = _cache_size(cache)
            rows.append({"phase": "cold" if i == 0 else "warm", "run": i, "status": status, "wall_s": wall, "planning_s": planning,
                         "overhead_s": wall - planning, "cache_files": files, "cache_bytes": size})  # fmt: skip
        for i in range(HELP_RUNS):
            wall, done = _timed([*base, "--help"], env)
            if done.returncode != 0:
                raise SimulationError(f"--startup: vmcdp --help exited {done.returncode}")
            files, size = _cache_size(cache)
            rows.append({"phase": "vmcdp --help", "run": i, "status": "exit 0", "wall_s": wall, "planning_s": 0.0, "overhead_s": wall,
                         "cache_files": files, "cache_bytes": size})  # fmt: skip
    return rows


def write_startup_markdown(rows: list[dict], path: Path) -> None:
    """``startup.md``: the rows, then the warm runs' wall time against planning + start-up (medians)."""
    from vmcdp_cli.experiment.bench import markdown_table
    from vmcdp_cli.formatting import human_seconds

    frame = pd.DataFrame(rows)
    warm = frame[frame["phase"] == "warm"]
    start = float(frame[frame["phase"] == "vmcdp --help"]["wall_s"].median())
    lines = markdown_table(rows, STARTUP_MD_COLUMNS)
    if len(warm):
        wall, planning = float(warm["wall_s"].median()), float(warm["planning_s"].median())
        lines += ["", f"Warm run (median): {human_seconds(wall)} wall against {human_seconds(planning)} of planning "
                      f"+ {human_seconds(start)} of start-up (`vmcdp --help`, median): "
                      f"{wall / (planning + start):.3g}x."]  # fmt: skip
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
