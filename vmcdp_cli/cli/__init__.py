"""The ``vmcdp`` command: a thin Typer client of the public API (:mod:`vmcdp_cli.cli.app`)."""

from vmcdp_cli.cli.app import app, main

__all__ = ["app", "main"]
