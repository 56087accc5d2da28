"""Write, then publish: how every vmcdp command that writes a result directory touches the disk.

A command that writes ``DIR`` (``run``, ``compare``, ``bench``; ``sweep`` takes
steps 1 and 2 for its directory and writes it in place, each cell through all four)

1. checks ``DIR`` before anything is computed: not a symbolic link, not a file,
   its name short enough, its first existing ancestor a directory; when ``DIR``
   already holds files, ``--overwrite`` is required and ``DIR`` must be a vmcdp
   result (:func:`is_vmcdp_result`), so that no other directory is ever deleted;
2. takes an exclusive lock, ``.DIR.vmcdp-lock`` beside ``DIR`` (``fcntl.flock``:
   the kernel drops it when the process dies, even by ``kill -9``); a second
   writer on the same ``DIR`` is refused (exit 2);
3. writes everything into a fresh sibling ``.DIR.vmcdp-tmp-XXXXXXXX``, rows
   flushed as they are produced;
4. publishes at the end, whatever the outcome (complete, failed, interrupted; the
   manifest says which), but only when every file was written as the manifest
   says: the old ``DIR`` is renamed aside, the new one renamed to ``DIR``, the old
   one deleted. When a write fails (a full disk: ``ENOSPC``), nothing is published:
   ``DIR`` keeps its previous content, the lock is released and the staging
   directory is kept (:meth:`OutputDirectory.keep`) and named in the error.
   The next writer of ``DIR`` removes staging directories left that way or by a
   killed process, and says so (:meth:`OutputDirectory.claim`). A process killed with ``kill -9`` never publishes:
   ``DIR`` keeps its previous content and the partial rows stay in the hidden
   ``.DIR.vmcdp-tmp-*`` sibling. Publishing the outermost directory a command
   opened (a compare's, not the run it makes inside it) is the moment its results
   are final: from then on the command ignores signals
   (:func:`vmcdp_cli.signals.settle`), so a Ctrl-C while the summary is printed
   cannot report a complete result as interrupted.

A vmcdp result is recognised by its ``manifest.json``: a JSON object holding
the field :data:`MARKER` (``"vmcdp_result"``, whose value is the kind of
directory) or, for directories written before that field existed,
``"vmcdp_version"``; bench directories from before manifests are recognised by
their files (:func:`is_vmcdp_result`).
"""

from __future__ import annotations

import fcntl
import json
import os
import secrets
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from vmcdp_cli.errors import ConfigError, ResultsExistError
from vmcdp_cli.signals import settle

#: Result directories opened in the main thread and not yet published or discarded.
_OPEN_IN_MAIN = [0]

#: The manifest field that marks a directory as a vmcdp result; its value is "run", "compare" or "bench".
MARKER = "vmcdp_result"
#: Longest directory name accepted for --out (the staging sibling adds about 24 bytes to it).
MAX_NAME_BYTES = 200
_MAX_MANIFEST_BYTES = 1_000_000
_SIGNALS = {s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None}


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a reader sees the old or the new content, never a mix.

    The text goes to a temporary file in the same directory, is flushed to disk
    (``fsync``) and then renamed over ``path`` with ``os.replace``.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}")
    try:
        with tmp.open("w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_with(path: Path, write) -> None:
    """Let ``write(tmp)`` write a temporary file beside ``path``, then rename it over ``path``.

    A write that fails (a full disk) leaves ``path`` as it was, never empty or half-written,
    and removes the temporary file. Used for figures, which matplotlib writes itself.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_manifest(directory: Path) -> dict | None:
    """The manifest of ``directory`` as a dict, or None when it has none that parses."""
    path = Path(directory) / "manifest.json"
    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_MANIFEST_BYTES:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) else None


def check_result_manifest(directory: Path, label: str, statuses: tuple[str, ...] | None, required: bool) -> dict | None:
    """The manifest of a result read as input (``compare --from``, ``plot``), refused unless it is sound.

    Parameters
    ----------
    label : the option or argument named in the error (``--from``, ``RUN_DIR``)
    statuses : the ``status`` values accepted (None: any finished one, i.e. not ``running``)
    required : refuse a directory without ``manifest.json`` (otherwise None is returned)

    Raises
    ------
    ConfigError
        ``LABEL: DIR/manifest.json is not a vmcdp manifest`` (garbage, not a JSON object, no marker),
        or names the status that is not accepted.
    """
    path = Path(directory) / "manifest.json"
    if not os.path.lexists(path):
        if required:
            raise ConfigError.single(label, f"{directory} holds no manifest.json (is it a vmcdp result?)")
        return None
    manifest = read_manifest(directory)
    if manifest is None or not (MARKER in manifest or "vmcdp_version" in manifest):
        raise ConfigError.single(label, f"{path} is not a vmcdp manifest (unreadable, or no {MARKER!r} field)")
    status = manifest.get("status")
    accepted = statuses if statuses is not None else ("complete", "failed", "interrupted")
    if status not in accepted:
        what = "was still running or was killed" if status == "running" else f"says status {status!r}"
        raise ConfigError.single(label, f"{directory}: its manifest {what}; only {' or '.join(accepted)} results are read")
    return manifest


#: What ``vmcdp bench`` wrote before bench directories had a manifest: exactly these files, CSVs headed "method,".
_LEGACY_BENCH = ({"bench.csv"}, {"scaling.csv", "slopes.csv", "scaling.png"})


def is_vmcdp_result(directory: Path) -> bool:
    """True when ``directory`` holds a vmcdp manifest (see the module docstring).

    A bench or scaling directory written before manifests existed (exactly
    ``bench.csv``, or ``scaling.csv``, ``slopes.csv`` and ``scaling.png``, each CSV
    starting with the column ``method``) counts too.
    """
    manifest = read_manifest(directory)
    if manifest is not None:
        return MARKER in manifest or "vmcdp_version" in manifest
    try:
        names = {p.name for p in Path(directory).iterdir()}
        if names not in _LEGACY_BENCH:
            return False
        for name in names - {"scaling.png"}:
            with (Path(directory) / name).open("rb") as fh:
                if not fh.read(7) == b"method,":
                    return False
    except OSError:
        return False
    return True


def check_output_path(target: Path, overwrite: bool, option: str = "--out") -> None:
    """Refuse (ConfigError, exit 2) an output path that cannot be written or must not be replaced."""
    target = Path(target)
    name = os.fsencode(target.name)
    if not target.name or target.name in (".", ".."):
        raise ConfigError.single(option, f"{target} does not name a directory")
    if len(name) > MAX_NAME_BYTES:
        raise ConfigError.single(option, f"the directory name is {len(name)} bytes long; at most {MAX_NAME_BYTES}")
    if target.is_symlink():
        raise ConfigError.single(option, f"{target} is a symbolic link; give the directory itself")
    ancestor = target.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        if ancestor.is_symlink():
            raise ConfigError.single(option, f"{ancestor} is a dangling symbolic link")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError.single(option, f"{ancestor} is not a directory")
    if target.exists():
        if not target.is_dir():
            raise ResultsExistError.single(str(target), "exists and is not a directory")
        if any(target.iterdir()):
            if not overwrite:
                raise ResultsExistError.single(str(target), "already holds results; pass --overwrite to replace them")
            if not is_vmcdp_result(target):
                raise ResultsExistError.single(
                    str(target), f"is not a vmcdp result directory (no manifest.json with a {MARKER!r} field); "
                    "refusing to replace it"
                )  # fmt: skip


class OutputDirectory:
    """One writer's claim on a result directory: lock, private staging directory, publish.

    Parameters
    ----------
    target : Path
        The directory the results end up in.
    overwrite : bool
        Replace a vmcdp result already in ``target``.

    Examples
    --------
    >>> out = OutputDirectory(Path("results/runs/x"), overwrite=False)   # doctest: +SKIP
    >>> stage = out.open()           # write files under stage
    >>> out.publish(); out.release()
    """

    def __init__(self, target: Path, overwrite: bool, option: str = "--out"):
        self.target = Path(target)
        self.overwrite = overwrite
        self.option = option
        self.staging: Path | None = None
        self._counted = False  # counted in _OPEN_IN_MAIN
        self._lock_fd: int | None = None
        self._file_lock: FileLock | None = None
        self._lock_path = self.target.parent / f".{self.target.name}.vmcdp-lock"

    def claim(self) -> None:
        """Check the target and take the lock, without a staging directory (a sweep writes ``target`` in place).

        Hidden directories a dead writer left beside ``target`` (``.NAME.vmcdp-tmp-*`` it never
        published, ``.NAME.vmcdp-old-*`` it never deleted) are removed once the lock is held (no live
        writer can own them then), each named in a :class:`~vmcdp_cli.errors.ConfigWarning`.
        """
        check_output_path(self.target, self.overwrite, self.option)
        with self._released_on_failure():
            self.target.parent.mkdir(parents=True, exist_ok=True)
            self._lock()
            check_output_path(self.target, self.overwrite, self.option)  # another writer may have published
            self._remove_stale()

    @contextmanager
    def _released_on_failure(self) -> Iterator[None]:
        """Release the lock if the body fails; an OSError becomes the option's exit-2 error (nothing written)."""
        try:
            yield
        except OSError as exc:
            self.release()
            raise ConfigError.single(self.option, f"cannot write {self.target}: {exc.strerror or exc}") from None
        except BaseException:
            self.release()
            raise

    def _remove_stale(self) -> None:
        import warnings

        from vmcdp_cli.errors import ConfigWarning

        prefixes = (f".{self.target.name}.vmcdp-tmp-", f".{self.target.name}.vmcdp-old-")
        for entry in sorted(self.target.parent.iterdir()):
            if entry.name.startswith(prefixes) and entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
                kind = "unpublished partial results" if ".vmcdp-tmp-" in entry.name else "a replaced result"
                warnings.warn(f"removed {entry}: {kind} left by an earlier vmcdp process that stopped before it "
                              "finished (killed, or the disk was full)", ConfigWarning, stacklevel=2)  # fmt: skip

    def open(self) -> Path:
        """Check the target, take the lock and create the staging directory; returns the staging path."""
        self.claim()
        with self._released_on_failure():
            self.staging = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.vmcdp-tmp-", dir=self.target.parent))
            os.chmod(self.staging, _directory_mode())  # mkdtemp's 0o700 would make published results private
        if threading.current_thread() is threading.main_thread():
            _OPEN_IN_MAIN[0] += 1
            self._counted = True
        return self.staging

    def _closed(self) -> None:
        if self._counted:
            _OPEN_IN_MAIN[0] -= 1
            self._counted = False

    def _lock(self) -> None:
        lock = FileLock(self._lock_path)
        if not lock.acquire(block=False):
            raise ConfigError.single(
                self.option, f"another vmcdp process is writing to {self.target} (lock {self._lock_path})"
            )
        self._file_lock = lock
        self._lock_fd = lock.fd

    def publish(self) -> Path:
        """Move the staging directory to the target (replacing the old one); returns the target."""
        if self.staging is None:
            raise RuntimeError("publish() before open()")
        old = None
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)  # the two renames are not interrupted
        try:
            if self._counted and _OPEN_IN_MAIN[0] == 1:
                settle()  # the command's own result: later signals are ignored (one held now is dropped)
            if os.path.lexists(self.target):
                old = self.target.parent / f".{self.target.name}.vmcdp-old-{secrets.token_hex(4)}"
                os.rename(self.target, old)
            os.rename(self.staging, self.target)
            self.staging = None
            self._closed()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.target

    def keep(self) -> Path | None:
        """Leave the staging directory where it is, unpublished (a write failed); returns its path.

        ``target`` keeps its previous content; the next writer of ``target`` removes the
        staging directory (:meth:`claim`).
        """
        kept, self.staging = self.staging, None
        self._closed()
        return kept

    def discard(self) -> None:
        """Delete the staging directory (nothing is published)."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
            self._closed()

    def release(self) -> None:
        """Drop the lock (and its file)."""
        self._closed()
        if self._file_lock is not None:
            self._file_lock.release()
            self._file_lock = None
            self._lock_fd = None


class FileLock:
    """An exclusive ``fcntl.flock`` on ``path``, the file removed when released.

    The kernel drops the lock when its holder dies (even by ``kill -9``); the file a
    dead holder left is taken over by the next one.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.fd: int | None = None

    def acquire(self, block: bool) -> bool:
        """Take the lock; with ``block`` wait for it, otherwise return False when another process holds it."""
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX if block else fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                return False
            except BaseException:
                os.close(fd)
                raise
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                return True
            os.close(fd)  # the previous holder removed the file between our open and flock: retry

    def release(self) -> None:
        if self.fd is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None


def _directory_mode() -> int:
    """The mode ``mkdir`` would give a new directory: 0o777 less the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask
