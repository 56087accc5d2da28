"""Typed exceptions. The library raises these; only the CLI maps them to exit codes."""

from __future__ import annotations


class VmcdpError(Exception):
    """Base class of every error vmcdp raises on purpose."""


class ConfigError(VmcdpError):
    """A configuration or usage problem (CLI exit code 2).

    Parameters
    ----------
    problems : list of (path, message)
        One entry per problem; ``path`` is a dotted field path such as ``grid.nodes``.
    """

    def __init__(self, problems: list[tuple[str, str]]):
        self.problems = list(problems)
        super().__init__("\n".join(f"{p}: {m}" if p else m for p, m in self.problems))

    @classmethod
    def single(cls, path: str, message: str) -> "ConfigError":
        return cls([(path, message)])


class ResultsExistError(ConfigError):
    """The output directory already holds results and ``overwrite`` was not given."""


class SimulationError(VmcdpError):
    """A runtime failure (CLI exit code 1): divergence, NaN, a state lost off the grid.

    ``summary`` holds the partial per-method totals when the failure came from the closed loop.
    """

    def __init__(self, message: str, summary=None):
        super().__init__(message)
        self.summary = summary


class ResultsNotWritten(SimulationError):
    """Writing the results failed (a full disk, an I/O error); nothing was published (CLI exit 1).

    ``kept`` is the unpublished staging directory holding what was written, or None.
    """

    def __init__(self, message: str, kept=None):
        super().__init__(message)
        self.kept = kept


class ControllerStateError(VmcdpError):
    """A :class:`~vmcdp_cli.control.controller.Controller` called out of order (``observe`` without ``act``)."""


class ConfigWarning(UserWarning):
    """A config that runs but not quite as written (e.g. a method listed twice); the CLI prints it."""
