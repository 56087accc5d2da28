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
"""

from __future__ import annotations

import signal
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
        if state["fired"]:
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
    for s in HANDLED:
        signal.signal(s, handler)
    try:
        yield
    finally:
        if not state["fired"]:
            for s, h in previous.items():
                signal.signal(s, h if h is not None else signal.SIG_DFL)
