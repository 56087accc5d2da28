"""SIGINT, SIGTERM and SIGHUP end a command the same way: as an :class:`Interrupted` exception.

:func:`interruptible` installs handlers (main thread only) that raise
:class:`Interrupted` (a ``KeyboardInterrupt``, so code that cleans up after
Ctrl-C cleans up after every one of these signals) on the first signal and
ignore every later one, so a burst of signals cannot interrupt the cleanup that
keeps the rows and writes the manifest. After an interruption the signals stay
ignored at the operating-system level (``SIG_IGN``, which the interpreter keeps
through its shutdown, unlike a Python handler); otherwise the previous handlers
are restored. The CLI exits with
``128 + signal number`` (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).

:func:`deferred` marks a short critical section (writing one trajectory row and
counting it): a signal that arrives inside it is held and raised when the
section ends, so the rows on disk and the rows a summary counts always agree.

A signal that arrives while a compiled (numba) kernel runs takes effect when
that kernel returns to Python; the dispatcher then reports the interruption as a
``SystemError`` whose cause is the :class:`Interrupted`, which
:func:`interruption_of` recovers.

Outside a command's own handling the process is covered too:

* **Start-up.** Importing vmcdp takes most of a second (numpy, numba, pandas,
  pydantic). When the interpreter was started as the ``vmcdp`` command
  (:func:`launched_as_cli`), ``vmcdp_cli/__init__.py`` installs
  :func:`install_startup_handler` before any of those imports: a signal then ends
  the process with one line ``interrupted by SIGINT`` on stderr and exit
  ``128 + N``, no traceback (nothing has been written yet). Only a signal in the
  few milliseconds before the interpreter reaches vmcdp's first line still gets
  Python's own handling.
* **After the results are final.** :func:`settle` (called when the command's
  result directory is published, and when a sweep's manifest is final) makes every
  later signal of the command a no-op, so a Ctrl-C while the summary is printed
  cannot turn a complete run into an "interrupted" exit; the CLI's ``main`` ignores
  the signals once the command has returned, for the interpreter's shutdown
  (``SIG_IGN`` survives it; a Python handler does not).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

#: The signals that interrupt a command.
HANDLED = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


class Interrupted(KeyboardInterrupt):
    """A command was stopped by a signal; ``signal_name`` says which (``"SIGTERM"``...)."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.signal_name = signal.Signals(signum).name
        super().__init__(f"interrupted by {self.signal_name}")


def interruption_of(exc: BaseException) -> KeyboardInterrupt | None:
    """The interruption behind ``exc`` (itself, or its ``__cause__``/``__context__`` chain), if any."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def signal_name(exc: BaseException) -> str:
    """The signal behind an interruption (a plain KeyboardInterrupt counts as SIGINT)."""
    return getattr(exc, "signal_name", "SIGINT")


def exit_code(exc: BaseException) -> int:
    """``128 + signal number`` of an interruption."""
    return 128 + getattr(exc, "signum", int(signal.SIGINT))


_DEFERRAL = {"depth": 0, "pending": None}
#: ``active``: an :func:`interruptible` block runs (main thread); ``settled``: :func:`settle` was called in it.
_PHASE = {"active": False, "settled": False}

#: ``python -m NAME`` values that start the vmcdp command.
_CLI_MODULES = ("vmcdp_cli", "vmcdp_cli.__main__", "vmcdp_cli.cli", "vmcdp_cli.cli.__main__", "vmcdp_cli.cli.app")


def launched_as_cli() -> bool:
    """True when this interpreter was started as the vmcdp command, not as a program that imports vmcdp.

    Read from the interpreter's own command line (``sys.orig_argv``, which nothing rewrites):
    the console script (a script named ``vmcdp``) or ``python -m vmcdp_cli`` /
    ``python -m vmcdp_cli.cli.app``. A Dask worker that multiprocessing spawned from the command
    (``python -c 'from multiprocessing.spawn ...'``, ``sys.argv`` copied from the parent) is not.
    """
    args = list(getattr(sys, "orig_argv", []))[1:]
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == "-m":
            return i + 1 < len(args) and args[i + 1] in _CLI_MODULES
        if arg.startswith("-m"):
            return arg[2:] in _CLI_MODULES
        if arg.startswith("-c") or arg == "-":
            return False
        if arg in ("-X", "-W", "--check-hash-based-pycs"):  # options whose value is the next word
            i += 2
            continue
        if arg.startswith("-"):
            i += 1
            continue
        return os.path.basename(arg) in ("vmcdp", "vmcdp.exe")  # the script the interpreter runs
    return False


def _startup_handler(signum, frame):  # noqa: ARG001 - signal handler signature
    """Outside a command's :func:`interruptible` block: end the process now, cleanly (ignored once settled)."""
    if _PHASE["settled"]:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001, S110 - a reentrant flush; the line below is written unbuffered
            pass
    try:
        os.write(2, f"interrupted by {signal.Signals(signum).name}\n".encode())
    finally:
        os._exit(128 + signum)


def install_startup_handler() -> None:
    """Handle SIGINT/SIGTERM/SIGHUP from here on: exit ``128 + N`` with one stderr line, no traceback.

    For the vmcdp process only (main thread): a library must not take over its
    caller's signals. :func:`interruptible` replaces the handler for a command's work
    and puts it back afterwards.
    """
    if threading.current_thread() is threading.main_thread():
        for s in HANDLED:
            signal.signal(s, _startup_handler)


def settle() -> None:
    """The command's results are final on disk: every later signal of this command is ignored.

    Meaningful inside :func:`interruptible` in the main thread (the CLI's command);
    elsewhere (a library caller, a Dask worker's thread) it does nothing. A signal
    held by :func:`deferred` is dropped too: what it would have interrupted is done.
    """
    if not _PHASE["active"] or threading.current_thread() is not threading.main_thread():
        return
    _PHASE["settled"] = True
    _DEFERRAL["pending"] = None
    ignore_signals()


def ignore_signals() -> None:
    """Ignore SIGINT/SIGTERM/SIGHUP for the rest of the process (the CLI, once its command has returned)."""
    if threading.current_thread() is threading.main_thread():
        for s in HANDLED:
            signal.signal(s, signal.SIG_IGN)


@contextmanager
def deferred():
    """Hold a signal that arrives inside this block and raise it as :class:`Interrupted` when the block ends.

    Only meaningful inside :func:`interruptible`; elsewhere (another thread, no
    handler installed) it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _DEFERRAL["depth"] += 1
    try:
        yield
    finally:
        _DEFERRAL["depth"] -= 1
    if _DEFERRAL["depth"] == 0 and _DEFERRAL["pending"] is not None:
        signum, _DEFERRAL["pending"] = _DEFERRAL["pending"], None
        raise Interrupted(signum)


@contextmanager
def interruptible():
    """Turn the first SIGINT/SIGTERM/SIGHUP into :class:`Interrupted`; ignore the rest (see module docs)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    state = {"fired": False}

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        if state["fired"] or _PHASE["settled"]:
            return
        state["fired"] = True
        for s in HANDLED:
            signal.signal(s, signal.SIG_IGN)
        if _DEFERRAL["depth"] > 0:
            _DEFERRAL["pending"] = signum
            return
        raise Interrupted(signum)

    previous = {s: signal.getsignal(s) for s in HANDLED}
    _DEFERRAL["pending"] = None
    _PHASE.update(active=True, settled=False)
    for s in HANDLED:
        signal.signal(s, handler)
    try:
        yield
    finally:
        _PHASE["active"] = False  # "settled" stays: the start-up handler, put back below, keeps ignoring
        if not state["fired"]:
            for s, h in previous.items():
                signal.signal(s, h if h is not None else signal.SIG_DFL)
