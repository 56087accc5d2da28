"""Run directories: the results contract of ``vmcdp run``.

A run directory holds

* ``config.yaml``: the resolved config (after ``--set`` overrides);
* ``manifest.json``: the marker ``"vmcdp_result": "run"``, versions, commit, command
  line, times and ``status`` (``running`` while it runs, then ``complete``, ``failed``
  or ``interrupted``; ``signal`` names the signal of an interrupted run), written
  atomically (temporary file + ``os.replace``);
* ``trajectory.csv``: one row per method and step, written and flushed as produced;
* ``summary.csv``: one row per method, rewritten atomically as each method ends (also for a method
  that failed or was interrupted, with its ``status``).

The directory is written in a hidden sibling and published when the run ends
(:mod:`vmcdp_cli.store.outdir`).
"""

from __future__ import annotations

import csv
import io
import json
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from vmcdp_cli._version import __version__
from vmcdp_cli.errors import ResultsExistError
from vmcdp_cli.store.outdir import MARKER, atomic_write_text, is_vmcdp_result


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


def command_as_typed(argv: list[str] | None = None, cwd: str | Path | None = None) -> list[str]:
    """The command line as a user types it, for manifests: ``["vmcdp", "run", "configs/uav.yaml", ...]``.

    The program is ``vmcdp`` whatever path or interpreter started it (``/venv/bin/vmcdp``,
    ``python -m vmcdp_cli``); an absolute path inside the working directory, alone or as the value
    of ``--opt=PATH``, is written relative to it. Other arguments are kept as given, so a result
    names no directory of the machine that made it unless the user typed one.
    """
    import os

    argv = list(sys.argv if argv is None else argv)
    base = Path(os.getcwd() if cwd is None else cwd)

    def relative(text: str) -> str:
        if not os.path.isabs(text):
            return text
        try:
            return Path(text).relative_to(base).as_posix() or "."
        except ValueError:
            return text

    out = ["vmcdp"]
    for arg in argv[1:]:
        if arg.startswith("--") and "=" in arg:
            key, value = arg.split("=", 1)
            out.append(f"{key}={relative(value)}")
        else:
            out.append(relative(arg))
    return out


def prepare_directory(out: Path, overwrite: bool) -> None:
    """Create ``out`` in place; refuse to touch existing results unless ``overwrite`` (and a vmcdp result).

    Commands publish through :class:`vmcdp_cli.store.outdir.OutputDirectory` instead; this
    in-place variant remains for callers that write a directory of their own.
    """
    if out.exists() and not out.is_dir():
        raise ResultsExistError.single(str(out), "exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise ResultsExistError.single(str(out), "already holds results; pass --overwrite to replace them")
        if not is_vmcdp_result(out):
            raise ResultsExistError.single(str(out), "is not a vmcdp result directory; refusing to replace it")
        for name in ("trajectory.csv", "summary.csv", "manifest.json", "config.yaml"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)


def base_manifest(kind: str) -> dict:
    """The fields every vmcdp manifest starts with: the marker, versions, commit and machine."""
    return {
        MARKER: kind,
        "vmcdp_version": __version__,
        "git_commit": git_commit(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "platform": platform.platform(),
        "cpu": cpu_model(),
    }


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


class AtomicCsv:
    """A small CSV file (summary.csv) rewritten whole and atomically on every new row.

    A reader, or a process killed mid-write, sees the previous rows or the new
    ones, never half a row.
    """

    def __init__(self, path: Path, columns: list[str]):
        self.path = path
        self.columns = list(columns)
        self.rows: list[dict] = []
        self._save()

    def write(self, row: dict) -> None:
        self.rows.append({k: _clean(v) for k, v in row.items()})
        self._save()

    def _save(self) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=self.columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_text(self.path, buffer.getvalue())

    def close(self) -> None:
        """Nothing to release (kept for symmetry with :class:`CsvAppender`)."""


class Manifest:
    """manifest.json, rewritten atomically whenever its content changes."""

    def __init__(self, path: Path, command_line: list[str], config_path: str | None, methods: list[str]):
        self.path = path
        self.data = base_manifest("run") | {
            "command_line": command_line,
            "config": config_path,
            "methods": methods,
            "started": _now(),
            "finished": None,
            "status": "running",
            "error": None,
            "signal": None,
            "method_status": {},
        }
        self.save()

    def save(self) -> None:
        atomic_write_text(self.path, json.dumps(self.data, indent=2) + "\n")

    def method_done(self, method: str, status: str) -> None:
        self.data["method_status"][method] = status
        self.save()

    def finish(self, status: str, error: str | None = None, signal: str | None = None) -> None:
        self.data.update(status=status, finished=_now(), error=error, signal=signal)
        self.save()
