"""Guarded reading of every file vmcdp takes as input: configs, ``paper_tables.yaml``, result CSVs.

Each reader refuses, with a :class:`~vmcdp_cli.errors.ConfigError` naming the
file, what is not a regular file (directories, character devices such as
``/dev/zero``, FIFOs), what is larger than its limit (read with a bounded
``read`` so that files whose ``st_size`` lies, as in ``/proc``, are bounded
too) or would need more memory than is available to read and parse, what
holds a NUL byte (a binary or sparse file, refused at the first chunk that has
one, so reading it costs one chunk of memory), what is empty, not UTF-8, not valid YAML/CSV, nested too deeply, or
missing required columns.
"""

from __future__ import annotations

import csv
import io
import os
import stat
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.safe_yaml import describe_yaml_error, load_yaml_text

#: Largest YAML file (config, resolved config, paper tables) vmcdp reads.
MAX_YAML_BYTES = 1_000_000
#: Largest result CSV (trajectory.csv of a long run) vmcdp reads.
MAX_CSV_BYTES = 2 * 2**30


#: Bytes read at a time; a file is checked chunk by chunk (a NUL byte ends the read).
READ_CHUNK_BYTES = 1 << 24
#: Memory a file may need while read and parsed, per byte of file (the bytes, the text, pandas' columns).
READ_MEMORY_FACTOR = 4


def available_memory() -> int | None:
    """Bytes of memory available to new allocations (``MemAvailable`` of ``/proc/meminfo``), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def read_text_file(path: str | Path, max_bytes: int, label: str | None = None) -> str:
    """The text of a regular, non-empty UTF-8 file of at most ``max_bytes`` bytes.

    Parameters
    ----------
    path : path of the file
    max_bytes : int
        Files longer than this are refused.
    label : str, optional
        The name used in error messages (default: the path).
    """
    name = label or str(path)
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ConfigError.single(name, "no such file") from None
    except OSError as exc:
        raise ConfigError.single(name, f"cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError.single(name, "is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError.single(name, "is not a regular file (a device, FIFO or socket)")
    if st.st_size > max_bytes:
        raise ConfigError.single(name, f"file is {st.st_size} bytes; files read here are limited to {max_bytes}")
    available = available_memory()
    if available is not None and st.st_size * READ_MEMORY_FACTOR > available:
        raise ConfigError.single(
            name, f"file is {st.st_size} bytes; reading it needs about {READ_MEMORY_FACTOR} times that in memory "
            f"and {available} bytes are available"
        )  # fmt: skip
    chunks: list[bytes] = []
    total = 0
    try:
        with p.open("rb") as fh:
            while total <= max_bytes:  # in chunks: a sparse or binary file is refused at its first NUL byte
                chunk = fh.read(min(READ_CHUNK_BYTES, max_bytes + 1 - total))
                if not chunk:
                    break
                nul = chunk.find(b"\0")
                if nul >= 0:
                    raise ConfigError.single(name, f"is not a text file (a NUL byte at offset {total + nul})")
                chunks.append(chunk)
                total += len(chunk)
    except OSError as exc:
        raise ConfigError.single(name, f"cannot be read: {exc.strerror or exc}") from None
    raw = b"".join(chunks)
    del chunks
    if len(raw) > max_bytes:
        raise ConfigError.single(name, f"file is longer than {max_bytes} bytes; files read here are limited to that")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError.single(name, f"is not UTF-8 text (byte {exc.start})") from None
    if not text.strip():
        raise ConfigError.single(name, "file is empty")
    return text


def read_yaml_file(path: str | Path, label: str | None = None, max_bytes: int = MAX_YAML_BYTES) -> Any:
    """Parse a YAML file with the guards of :mod:`vmcdp_cli.spec.safe_yaml` (duplicate keys, depth)."""
    text = read_text_file(path, max_bytes, label)
    try:
        return load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise ConfigError.single(label or str(path), describe_yaml_error(exc)) from None


def read_csv_file(
    path: str | Path,
    required: Sequence[str] = (),
    max_bytes: int = MAX_CSV_BYTES,
    numeric: Sequence[str] = (),
    filled: Sequence[str] = (),
):
    """A result CSV as a DataFrame, checked for truncation, ragged rows, required columns and cell types.

    A last line without its line terminator is what a run cut off mid-write
    leaves (kill -9, a full disk); it is dropped and reported through
    ``DataFrame.attrs["dropped_partial_line"]``. Rows with more or fewer fields
    than the header are refused, naming the line.

    Parameters
    ----------
    required : column names the file must have
    numeric : column names whose cells must be numbers (or empty); those present are
        converted to a numeric dtype, so later arithmetic cannot meet a string.
        Columns not in the file are skipped (``required`` says which must be there).
    filled : column names whose cells may not be empty (those present)

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    name = str(path)
    text = read_text_file(path, max_bytes, name)
    dropped = False
    if not text.endswith("\n"):
        cut = text.rfind("\n")
        text, dropped = (text[: cut + 1] if cut >= 0 else ""), True
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise ConfigError.single(name, "has no header line")
    header_fields = len(next(csv.reader([lines[0]])))
    for number, fields in enumerate(csv.reader(io.StringIO(text)), start=1):
        if fields and len(fields) != header_fields:
            raise ConfigError.single(
                name, f"line {number} has {len(fields)} fields but the header has {header_fields} "
                "(the file is truncated or was written by two runs at once)"
            )  # fmt: skip
    try:
        frame = pd.read_csv(io.StringIO(text))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise ConfigError.single(name, f"is not a valid CSV file: {exc}") from None
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise ConfigError.single(name, f"lacks the column(s) {', '.join(missing)}; is it a vmcdp result file?")
    require_numeric(frame, numeric, name)
    for column in (c for c in filled if c in frame.columns):
        empty = frame[column].isna().to_numpy()
        if empty.any():
            raise ConfigError.single(name, f"column {column}: line {_line(frame, empty)} has no value")
    frame.attrs["dropped_partial_line"] = dropped
    return frame


def _line(frame, bad) -> int:
    """The file line of the first row flagged in ``bad`` (line 1 is the header)."""
    return int(bad.argmax()) + 2


def require_numeric(frame, columns: Sequence[str], name: str) -> None:
    """Convert ``columns`` of ``frame`` (those present) to numbers in place; a cell that is not one is refused.

    Empty cells stay NaN (a run leaves some empty on purpose, e.g. ``arrival_time`` of a
    method that never arrived). ``name`` is the file named in the error.

    Raises
    ------
    ConfigError
        ``FILE: column C: line L holds 'abc', not a number``.
    """
    import pandas as pd

    for column in dict.fromkeys(c for c in columns if c in frame.columns):
        values = frame[column]
        if pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values):
            continue
        converted = pd.to_numeric(values, errors="coerce")
        bad = (converted.isna() & values.notna()).to_numpy()
        if bad.any():
            cell = str(values.iloc[int(bad.argmax())])
            shown = cell if len(cell) <= 40 else cell[:37] + "..."
            raise ConfigError.single(name, f"column {column}: line {_line(frame, bad)} holds {shown!r}, not a number")
        frame[column] = converted


def require_finite(frame, columns: Sequence[str], name: str) -> None:
    """Refuse a NaN or infinite cell in ``columns`` of ``frame`` (those present, already numeric).

    vmcdp writes finite numbers there (a run stops at the first non-finite state), so such a
    cell means the file was damaged or edited.

    Raises
    ------
    ConfigError
        ``FILE: column C: line L holds inf, not a finite number``.
    """
    import numpy as np

    for column in dict.fromkeys(c for c in columns if c in frame.columns):
        values = np.asarray(frame[column], dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            raise ConfigError.single(
                name, f"column {column}: line {_line(frame, bad)} holds {values[bad.argmax()]}, not a finite number"
            )


def is_regular_file(path: Path) -> bool:
    """True for an existing regular file (not a directory, device or FIFO); follows symlinks."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False
