"""Drawing helpers shared by the figures of :mod:`vmcdp_cli.plots.run` and :mod:`vmcdp_cli.plots.episodes`.

A zero-order-hold line, an angle wrapped near its command with the line broken at each wrap, and the
atomic save of a figure.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def save_figure(fig, out: Path, name: str, fmt: str) -> Path:
    """Write ``fig`` to ``out/name.fmt`` atomically and close it; the path written."""
    path = out / f"{name}.{fmt}"
    from vmcdp_cli.store.outdir import atomic_write_with

    try:  # a full disk leaves the previous figure, never an empty file
        atomic_write_with(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=130, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return path


def held(t: np.ndarray, y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A zero-order-hold signal: the last sample held for one more step (draw with ``drawstyle='steps-post'``)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) == 0:
        return t, y
    return np.append(t, t[-1] + dt), np.append(y, y[-1])


def wrapped_angle_line(t: np.ndarray, angle: np.ndarray, near: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """An angle state as plotted: wrapped to within pi of ``near`` (its command), the line broken at each wrap.

    Parameters
    ----------
    t, angle : ndarray, shape (N,)
    near : ndarray, shape (N,), optional
        The command at each time; the angle is shown as ``near + wrap(angle - near)``, so a state at its
        command modulo 2 pi is drawn on it. Without it, the angle is wrapped to (-pi, pi].

    Returns
    -------
    (t, y) : ndarray, shape (N + J,)
        With a NaN point inserted between two samples that the wrap puts more than pi apart (J of them),
        so that no vertical line is drawn across the seam.
    """
    from vmcdp_cli.model.systems.base import wrap_angle

    ref = np.zeros_like(angle) if near is None else np.asarray(near, dtype=float)
    y = ref + wrap_angle(np.asarray(angle, dtype=float) - ref)
    jumps = np.flatnonzero(np.abs(np.diff(y)) > np.pi) + 1
    if not len(jumps):
        return np.asarray(t, dtype=float), y
    t_mid = (np.asarray(t, dtype=float)[jumps - 1] + np.asarray(t, dtype=float)[jumps]) / 2.0
    return np.insert(np.asarray(t, dtype=float), jumps, t_mid), np.insert(y, jumps, np.nan)
