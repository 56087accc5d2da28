"""vmcdp: value iteration with search-space dimension reduction.

Implements classical value iteration (VI), inverse-dynamics value iteration
(ID-VI) and virtual-motion-camouflage ID value iteration (ID-VMC-VI) for
discrete-time control-affine systems ``x+ = F(x, theta) + G(x, theta) u``.
The library is usable without the command line; see :mod:`vmcdp_cli.cli`.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vmcdp")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]

# Before anything imports numba: its cache goes to a user-writable directory and cannot crash a run.
from .jit_cache import configure_numba_cache as _configure_numba_cache  # noqa: E402

_configure_numba_cache()
