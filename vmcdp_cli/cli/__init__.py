"""The ``vmcdp`` command: a thin Typer client of the public API.

The commands live in :mod:`vmcdp_cli.cli.app` (its Typer object is ``vmcdp_cli.cli.app.app``); only the
console-script entry point ``main`` is re-exported here, so that ``vmcdp_cli.cli.app`` always names the module.
"""

from vmcdp_cli.cli.app import main

__all__ = ["main"]
