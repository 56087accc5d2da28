"""Time the exported C step inside C: a closed loop's inputs replayed through ``vmcdp_step`` (``bench --backend c``).

``vmcdp bench --backend c`` closes the loop through the exported controller from Python (:class:`~vmcdp_cli.export.library.CPlanner`),
so its per-step time includes the ctypes call, the NumPy-to-pointer conversions and the reading of the C state
back into a :class:`~vmcdp_cli.planning.base.PlanInfo`: what a Python user of ``--backend c`` pays, not what the
step costs on a controller board. :func:`replay_step_seconds` compiles the exported files together with
:data:`REPLAY_C` (a bench-only file, never part of an export) and replays the states and commands of that closed
loop: ``vmcdp_init``, then per step ``vmcdp_observe`` with the previous state, the C step's previous control and the
new state (when the export has eq. 40), and ``vmcdp_step`` between two ``clock_gettime(CLOCK_MONOTONIC)`` reads,
as a C caller would run it. The estimate then evolves in C (the Python loop copied its own into the C state), so
the replayed steps are the same problem, not bit for bit the same steps; their statuses are returned beside the
times.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from vmcdp_cli.export.library import compile_sources

#: The bench-only replay driver, compiled with ``vmcdp_controller.c`` (C99 plus POSIX ``clock_gettime``).
REPLAY_C = r'''/* vmcdp bench --backend c only (not part of an export): replay a closed loop's states and commands through
   vmcdp_step, timing each call inside C with CLOCK_MONOTONIC. */
#define _POSIX_C_SOURCE 199309L
#include <time.h>

#include "vmcdp_controller.h"

int vmcdp_bench_replay(const double *states, const double *commands, int steps, double *seconds, int *statuses,
                       double *controls);

int vmcdp_bench_replay(const double *states, const double *commands, int steps, double *seconds, int *statuses,
                       double *controls)
{
    static vmcdp_state s;
    double u[VMCDP_M];
    struct timespec t0, t1;
    int k, j;
    vmcdp_init(&s);
    for (k = 0; k < steps; ++k) {
#if VMCDP_ADAPTATION
        if (k > 0) (void)vmcdp_observe(&s, states + (k - 1) * VMCDP_N, u, states + k * VMCDP_N);
#endif
        if (clock_gettime(CLOCK_MONOTONIC, &t0) != 0) return -1;
        statuses[k] = vmcdp_step(&s, states + k * VMCDP_N, commands + k * VMCDP_K, u);
        if (clock_gettime(CLOCK_MONOTONIC, &t1) != 0) return -1;
        seconds[k] = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        for (j = 0; j < VMCDP_M; ++j) controls[k * VMCDP_M + j] = u[j];
    }
    return 0;
}
'''


class ReplayDriver:
    """The exported controller in ``directory`` compiled once with :data:`REPLAY_C` and loaded.

    Parameters
    ----------
    directory : path
        A directory holding an exported controller (``vmcdp_controller.c`` / ``.h``); the replay library is built there.

    Raises
    ------
    SimulationError
        The replay library does not compile.
    """

    def __init__(self, directory: str | Path):
        directory = Path(directory)
        (directory / "vmcdp_bench_replay.c").write_text(REPLAY_C, encoding="utf-8")
        path = compile_sources(directory, directory / "libvmcdp_replay.so", ["vmcdp_controller.c", "vmcdp_bench_replay.c"])
        self.lib = ctypes.CDLL(str(path))
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        self.lib.vmcdp_bench_replay.argtypes = [dp, dp, ctypes.c_int, dp, ip, dp]
        self.lib.vmcdp_bench_replay.restype = ctypes.c_int

    def run(self, states: np.ndarray, commands: np.ndarray, controls: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Replay one closed loop from ``vmcdp_init``: see :func:`replay_step_seconds` for the arrays."""
        from vmcdp_cli.errors import SimulationError

        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        states = np.ascontiguousarray(states, dtype=float)
        commands = np.ascontiguousarray(commands, dtype=float)
        steps = states.shape[0]
        seconds = np.zeros(steps)
        statuses = np.zeros(steps, dtype=np.intc)
        u = np.zeros((steps, int(controls)))
        code = self.lib.vmcdp_bench_replay(states.ctypes.data_as(dp), commands.ctypes.data_as(dp), steps,
                                           seconds.ctypes.data_as(dp), statuses.ctypes.data_as(ip), u.ctypes.data_as(dp))  # fmt: skip
        if code != 0:
            raise SimulationError("clock_gettime(CLOCK_MONOTONIC) failed in the C replay")
        return seconds, statuses.astype(int), u


def replay_step_seconds(directory: str | Path, states: np.ndarray, commands: np.ndarray, controls: int,
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Seconds of each ``vmcdp_step`` of a replayed closed loop, timed in C, each step's status and control.

    Parameters
    ----------
    directory : path
        A directory holding an exported controller (``vmcdp_controller.c`` / ``.h``); the replay library is built there.
    states : ndarray, shape (steps, n)
        The measured state of each step.
    commands : ndarray, shape (steps, k)
        The command of each step (planning coordinates).
    controls : int
        m, the number of controls.

    Returns
    -------
    seconds : ndarray, shape (steps,)
    statuses : ndarray of int, shape (steps,)
        ``vmcdp_step``'s return value (0 ok, 1 fallback, 2 degenerate, -1 no safe control).
    u : ndarray, shape (steps, m)
        The control each replayed step returned.

    Raises
    ------
    SimulationError
        The replay library does not compile, or ``clock_gettime`` failed.
    """
    return ReplayDriver(directory).run(states, commands, controls)
