"""The installed distribution's version (the standard library only, so any layer may import it)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vmcdp")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
