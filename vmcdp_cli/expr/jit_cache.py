"""Where compiled kernels live, and how a generated kernel module is written and imported.

Design (issue 17)
-----------------
* One user-writable cache directory: ``$VMCDP_CACHE_DIR``, else ``$XDG_CACHE_HOME/vmcdp``, else
  ``~/.cache/vmcdp``. :func:`configure_numba_cache` points numba's own cache there
  (``NUMBA_CACHE_DIR``, unless the user set it) before numba is first imported, so a read-only
  install still caches.
* Per-system kernel modules are *generated source* (see :mod:`vmcdp_cli.model.codegen`), written once
  to ``<cache>/kernels/vmcdp_kernels_<hash>.py`` where the hash covers the source itself, the
  sources it imports from, the vmcdp version and the numba version. The file is written to a
  temporary name and moved into place with :func:`os.replace` (atomic; concurrent writers write
  identical bytes), never rewritten once correct, and imported with :mod:`importlib`. Every
  function in it is ``@njit(cache=True)`` with only arrays, scalars and tuples of them (the structures of
  :mod:`vmcdp_cli.planning.kernels.kernel_args`, each type defined once there) as arguments, so numba's index for it holds one entry per signature and stops growing
  after the first run.
* Every compiled function of the package is keyed by everything it can call (issue 31). numba
  invalidates a cached function only when *its own* file changes, so a caller in ``uav.py``
  would keep the compiled body of an edited ``saturation.scale_into_box`` forever. One locator
  (:class:`numba.core.caching` locator subclass, installed by :func:`install_keyed_locator`) files
  every cached dispatcher defined in the package or in a generated kernel module under
  ``<numba cache>/<kernel_sources_key()>/``: a hash of the numba, vmcdp and Python versions and of
  the text of every ``.py`` file of the package (:func:`kernel_source_files`: what any compiled
  function can reach, rounded up to the whole package). Editing any of them moves every kernel to
  a fresh directory (one cold compile per edit, for a developer; none for an installed release).
  Generated modules take the same hash in their file name, so they never link against an older
  callee either. Directories of earlier keys are
  left in place (another process of that version may be using them); deleting
  ``<cache>/numba`` at any time only costs one cold compile.
* A corrupt or unreadable cache never crashes a run: numba's cache load and save are wrapped so
  that any failure there is a cache miss (compile in memory), reported once on stderr (one line,
  whether loading, saving or both failed). An index file that cannot be read is deleted and
  rebuilt by the save, so garbage costs one recompiling run, not every run after it; a garbage
  data file is overwritten by the same save. A kernel directory that cannot be written falls back
  to a private temporary directory.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import importlib.util
import os
import shutil
import sys
import tempfile
import types
from pathlib import Path

_WARNED: set[str] = set()
_MODULES: dict[str, types.ModuleType] = {}
_PRIVATE_DIR: Path | None = None  # used when the cache directory cannot be written
_PACKAGE_DIR = Path(__file__).resolve().parent.parent  # vmcdp_cli/
_GENERATED_PREFIX = "vmcdp_kernels_"  # file names of the generated kernel modules (load_kernel_module)


def cache_dir() -> Path:
    """The vmcdp cache directory (not created here)."""
    env = os.environ.get("VMCDP_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "vmcdp"


def warn_once(key: str, message: str) -> None:
    """Print ``message`` on stderr the first time ``key`` is seen in this process."""
    if key not in _WARNED:
        _WARNED.add(key)
        print(f"vmcdp: {message}", file=sys.stderr)


def configure_numba_cache() -> None:
    """Point numba's cache at the vmcdp cache directory unless the user chose one; make it fail-safe.

    Called from ``vmcdp_cli/__init__.py`` before anything else imports numba (every solver module
    does). If numba was already imported (a user's script imported it first), its live
    configuration is updated too.
    """
    if not os.environ.get("NUMBA_CACHE_DIR"):
        os.environ["NUMBA_CACHE_DIR"] = str(_writable(cache_dir() / "numba"))
        if "numba" in sys.modules:  # configuration was read at numba's import: update it
            from numba.core import config

            config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    install_failsafe_cache()
    install_keyed_locator()


def _private_dir() -> Path:
    """A temporary cache directory for this process, removed at exit."""
    global _PRIVATE_DIR
    if _PRIVATE_DIR is None:
        _PRIVATE_DIR = Path(tempfile.mkdtemp(prefix="vmcdp-cache-"))
        atexit.register(shutil.rmtree, _PRIVATE_DIR, True)
    return _PRIVATE_DIR


def _writable(directory: Path) -> Path:
    """``directory`` if it can be created and written, else a private temporary directory (said once).

    numba refuses to decorate a ``cache=True`` function when no cache location is writable, so an
    unwritable cache directory must be replaced before any kernel module is imported.
    """
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
        return directory
    except OSError as exc:
        private = _private_dir()
        warn_once("cache-dir", f"cannot write the cache under {directory} ({exc}); using {private} for this run")
        return private / "numba"


def install_failsafe_cache() -> None:
    """Make numba's on-disk cache load and save failures a miss instead of a crash.

    A garbage index or data file (``pickle`` errors), a vanished object while saving the index
    (``ReferenceError``) or a directory without permission would otherwise propagate out of the
    first call of a kernel. Idempotent.
    """
    from numba.core import caching

    cls = caching.Cache
    if getattr(cls, "_vmcdp_failsafe", False):
        return
    load, save = cls.load_overload, cls.save_overload

    def load_overload(self, sig, target_context):
        try:
            return load(self, sig, target_context)
        except Exception as exc:  # noqa: BLE001 - any cache failure is a miss
            warn_once("cache", f"the JIT cache is unreadable ({type(exc).__name__}: {exc}); compiling in memory "
                      "and rewriting it")  # fmt: skip
            return None

    def save_overload(self, sig, data):
        try:
            save(self, sig, data)
            return
        except Exception as exc:  # noqa: BLE001 - a failed save only costs a recompile next time
            failure = exc
        if _drop_unreadable_index(self):  # garbage in the index: rebuild it rather than recompile forever
            try:
                save(self, sig, data)
                return
            except Exception as exc:  # noqa: BLE001
                failure = exc
        warn_once("cache", f"the JIT cache could not be written ({type(failure).__name__}: {failure}); "
                  "compiled kernels are kept in memory only")  # fmt: skip

    cls.load_overload, cls.save_overload = load_overload, save_overload
    cls._vmcdp_failsafe = True


def _drop_unreadable_index(cache) -> bool:
    """Delete a numba cache's index file if it cannot be read; whether it did.

    numba reads the index before every save, so an index full of garbage would make every later
    save fail, and every later run compile again. A readable index is never touched (another
    process may be adding to it).
    """
    cache_file = getattr(cache, "_cache_file", None)
    index = getattr(cache_file, "_index_path", None)
    if index is None:
        return False
    try:
        cache_file._load_index()
        return False
    except Exception:  # noqa: BLE001 - unreadable: garbage, truncated, wrong pickle
        pass
    try:
        os.unlink(index)
    except OSError:
        return False
    return True


# --- the cache key of every compiled function: the kernel sources it can reach -------------------

def kernel_source_files(package_dir: Path | None = None) -> list[Path]:
    """The files every compiled function of the package can reach: every ``.py`` file of it, sorted.

    A compiled function can call the compiled functions and read the module-level values of every
    module its own module imports, transitively. That closure, taken from the modules that import
    numba, held 54 of the package's 59 modules when this was written (``bench.py`` imports numba
    and, through the runner, nearly everything), so the whole package is hashed: the same cost in
    practice, and nothing to keep up to date when a module starts calling another.

    Parameters
    ----------
    package_dir : Path, optional
        The ``vmcdp_cli`` directory; the one this module was loaded from by default.
    """
    root = package_dir or _PACKAGE_DIR
    return sorted(path for path in root.rglob("*.py") if "__pycache__" not in path.parts)


@functools.lru_cache(maxsize=1)
def kernel_sources_key() -> str:
    """Hash of the versions and of every kernel source (:func:`kernel_source_files`); one per process.

    It names the directory under numba's cache where every compiled function of the package is
    filed, and is part of every generated module's name, so an edit to any function a kernel can
    call gives every kernel a fresh cache entry.
    """
    h = hashlib.sha256(_versions().encode())
    for path in kernel_source_files():
        h.update(b"\0" + path.relative_to(_PACKAGE_DIR).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def _is_kernel_file(py_file: str) -> bool:
    """Whether numba should file ``py_file``'s compiled functions under the kernel-sources key."""
    path = Path(py_file)
    if path.name.startswith(_GENERATED_PREFIX):
        return True
    try:
        return path.resolve().is_relative_to(_PACKAGE_DIR)
    except OSError:
        return False


def install_keyed_locator() -> None:
    """File every cached numba function of vmcdp under ``<numba cache>/<kernel_sources_key()>``.

    Puts a locator first in numba's list; it claims only functions defined in the package or in a
    generated kernel module (other libraries' cached functions are untouched) and otherwise
    behaves as numba's ``NUMBA_CACHE_DIR`` locator (the index still checks the function's own file
    too). Idempotent. ``NUMBA_CACHE_LOCATOR_CLASSES``, where a numba version has it, overrides it.
    """
    from numba.core import caching, config

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if any(getattr(cls, "_vmcdp_keyed", False) for cls in impl._locator_classes):
        return

    class KernelSourcesLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """numba's user-directory locator, one directory level deeper: the kernel-sources key."""

        _vmcdp_keyed = True

        def __init__(self, py_func, py_file, base: str | None = None):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            base = base or config.CACHE_DIR or str(cache_dir() / "numba")
            self._cache_path = os.path.join(base, kernel_sources_key(), self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _is_kernel_file(py_file):
                return None
            locator = super().from_function(py_func, py_file)
            if locator is None and os.path.exists(py_file):
                # never fall through to numba's unkeyed locators: they would serve stale callees
                locator = cls(py_func, py_file, base=str(_private_dir() / "numba"))
                try:
                    locator.ensure_cache_path()
                except OSError:
                    return None
                warn_once("cache-dir", f"cannot write the cache under {os.path.dirname(locator._cache_path)}; "
                          f"using {_private_dir()} for this run")  # fmt: skip
            return locator

    impl._locator_classes = [KernelSourcesLocator, *impl._locator_classes]


def _versions() -> str:
    import numba

    from vmcdp_cli._version import __version__

    return f"vmcdp {__version__}; numba {numba.__version__}; python {sys.version_info[:2]}"


def source_key(source: str, dependencies: tuple[str, ...] = ()) -> str:
    """Hash of a generated module: its text, the kernel sources (and versions), the files it imports from.

    :func:`kernel_sources_key` already covers every package file a generated module can import;
    ``dependencies`` are hashed as well, for files outside the package.
    """
    h = hashlib.sha256()
    h.update(kernel_sources_key().encode())
    h.update(source.encode())
    for path in dependencies:
        h.update(b"\0" + Path(path).read_bytes())
    return h.hexdigest()[:24]


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _ensure_file(directory: Path, name: str, source: str) -> Path:
    """``directory/name`` holding exactly ``source``, written only if missing or different.

    A file that is there but holds something else (garbage, a hand edit, a torn copy) is rewritten
    and reported in the cache's one stderr line: its name is the hash of the right text, so any other
    content is damage, never a newer version.
    """
    path = directory / name
    damaged = False
    try:
        if path.read_text(encoding="utf-8") == source:
            return path
        damaged = True
    except FileNotFoundError:
        pass
    except (OSError, UnicodeDecodeError):
        damaged = path.exists()
    if damaged:
        warn_once("cache", f"the JIT cache's kernel file {path} did not hold the source its name promises; rewritten")
    _write_atomic(path, source)
    return path


def load_kernel_module(source: str, dependencies: tuple[str, ...] = ()) -> types.ModuleType:
    """Import generated kernel source through the cache directory (one module object per hash).

    Parameters
    ----------
    source : str
        Module text from :mod:`vmcdp_cli.model.codegen` (already checked against its token whitelist).
    dependencies : tuple of str
        Files whose ``@njit`` functions the source imports; their text is part of the key, since
        numba does not invalidate a caller's cache when a callee changes (package files are
        covered by :func:`kernel_sources_key` in any case).
    """
    key = source_key(source, dependencies)
    if key in _MODULES:
        return _MODULES[key]
    install_failsafe_cache()
    install_keyed_locator()
    name = f"{_GENERATED_PREFIX}{key}"
    try:
        path = _ensure_file(cache_dir() / "kernels", name + ".py", source)
    except OSError as exc:
        private = _private_dir()
        warn_once("cache-dir", f"cannot write the cache under {cache_dir()} ({exc}); using {private} for this run")
        path = _ensure_file(private / "kernels", name + ".py", source)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    _MODULES[key] = module
    return module
