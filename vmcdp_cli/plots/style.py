"""Line styles and labels of the figures, read from the method registry (:mod:`vmcdp_cli.methods`)."""

from vmcdp_cli.methods import METHOD_LABELS, METHOD_NAMES, METHOD_TABLE

METHOD_STYLE = {row.name: dict(row.style) for row in METHOD_TABLE}
METHOD_LABEL = METHOD_LABELS
METHOD_ORDER = METHOD_NAMES
COMMAND_STYLE = {"linestyle": "-.", "color": "0.3", "linewidth": 1.0}
