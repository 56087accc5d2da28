"""Run directories: the results contract of ``vmcdp run``.

A run directory holds

* ``config.yaml``: the resolved config (after ``--set`` overrides);
* ``manifest.json``: versions, commit, command line, times and ``status``
  (``running`` while it runs, then ``complete``, ``failed`` or ``interrupted``);
* ``trajectory.csv``: one row per method and step, written and flushed as produced;
* ``summary.csv``: one row per method, appended as each method finishes.
"""

from __future__ import annotations

import csv
import json
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from . import __version__
from .errors import ResultsExistError


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def git_commit() -> str | None:
    """The commit of the source tree vmcdp runs from, when it is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def prepare_directory(out: Path, overwrite: bool) -> None:
    """Create ``out``; refuse to touch existing results unless ``overwrite``."""
    if out.exists() and not out.is_dir():
        raise ResultsExistError.single(str(out), "exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise ResultsExistError.single(str(out), "already holds results; pass --overwrite to replace them")
        for name in ("trajectory.csv", "summary.csv", "manifest.json", "config.yaml"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)


def _clean(value):
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


class CsvAppender:
    """A CSV file written row by row with a fixed header, flushed after every row."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = path
        self.columns = list(columns)
        new = not path.exists() or path.stat().st_size == 0
        self._fh = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._fh, fieldnames=self.columns, extrasaction="ignore")
        if new:
            self._writer.writeheader()
            self._fh.flush()

    def write(self, row: dict) -> None:
        self._writer.writerow({k: _clean(v) for k, v in row.items()})
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


class Manifest:
    """manifest.json, rewritten whenever its content changes."""

    def __init__(self, path: Path, command_line: list[str], config_path: str | None, methods: list[str]):
        self.path = path
        self.data = {
            "vmcdp_version": __version__,
            "git_commit": git_commit(),
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "platform": platform.platform(),
            "cpu": cpu_model(),
            "command_line": command_line,
            "config": config_path,
            "methods": methods,
            "started": _now(),
            "finished": None,
            "status": "running",
            "error": None,
        }
        self.save()

    def save(self) -> None:
        self.path.write_text(json.dumps(self.data, indent=2) + "\n", encoding="utf-8")

    def finish(self, status: str, error: str | None = None) -> None:
        self.data.update(status=status, finished=_now(), error=error)
        self.save()
