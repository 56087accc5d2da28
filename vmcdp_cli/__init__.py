"""vmcdp: value iteration with search-space dimension reduction.

Implements classical value iteration (VI), inverse-dynamics value iteration
(ID-VI) and virtual-motion-camouflage ID value iteration (ID-VMC-VI) for
discrete-time control-affine systems ``x+ = F(x, theta) + G(x, theta) u``.
The library is usable without the command line: ``vmcdp_cli.load``, ``vmcdp_cli.simulate``,
``scenario.controller(method)`` and the other names of :mod:`vmcdp_cli.api` (``docs/api.md``).
"""

import os

from vmcdp_cli import signals as _signals  # the standard library only

# First, before the imports below (most of a second): when this process is the vmcdp command, a
# Ctrl-C or SIGTERM during start-up ends it with one line and exit 128 + N, not a KeyboardInterrupt
# traceback from inside numba's import. A program that merely imports vmcdp keeps its own handlers.
if _signals.launched_as_cli():
    _signals.install_startup_handler()

# Before numpy loads OpenBLAS: one BLAS thread unless the user chose otherwise. Every matrix vmcdp
# hands to BLAS is small (an inertia, a Jacobian, an LQR Riccati), and OpenBLAS's idle worker
# threads spin on the cores between calls: on the 2-core benchmark machine they slowed each
# ID-VMC-VI planning step that followed an adaptation step by up to 2x (Example 1's median
# ~44 -> ~26 us per step inside a run, Example 2's ~105 -> ~58 us). Set OPENBLAS_NUM_THREADS
# (or MKL_NUM_THREADS) to override; it has no effect if numpy was imported before vmcdp_cli.
for _blas_threads in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas_threads, "1")

from vmcdp_cli._version import __version__  # noqa: E402

#: The public API (:mod:`vmcdp_cli.api`), imported on first use (PEP 562) so that ``import vmcdp_cli``
#: stays cheap: ``vmcdp_cli.load``, ``vmcdp_cli.simulate``, ``vmcdp_cli.Controller``, ...
_API_NAMES = (
    "BenchResult", "Controller", "RunResult", "Scenario", "SimulationSettings", "StepInfo", "SweepPlan",
    "ValueFunction", "bench", "compare", "estimate", "load", "prepare_sweep", "run", "simulate", "sweep",
    "sweep_summary", "value_function",
)  # fmt: skip
__all__ = ["__version__", *_API_NAMES]


def __getattr__(name: str):
    """Resolve a public API name on first access (``vmcdp_cli.load`` imports :mod:`vmcdp_cli.api`)."""
    if name in _API_NAMES:
        from vmcdp_cli import api

        value = getattr(api, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

# Before anything imports numba: its cache goes to a user-writable directory and cannot crash a run.
from vmcdp_cli.expr.jit_cache import configure_numba_cache as _configure_numba_cache  # noqa: E402

_configure_numba_cache()
