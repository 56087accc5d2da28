"""How the inverse-dynamics law brings its control back into the control box (``solver.saturation``, issue 15).

* ``per_axis`` (the default, the paper's reading so far): every component is clipped to
  ``[u_lower_j, u_upper_j]`` on its own; the direction of the control changes when some but not all
  components saturate.
* ``scale``: the whole vector is moved back along the segment from a centre ``u_c`` toward the
  unsaturated control ``u*``::

      u = u_c + s (u* - u_c),   s = max { s' in (0, 1] : u_c + s' (u* - u_c) in the box }

  so ``u = u*`` when ``u*`` is admissible and otherwise ``u`` lies on the box's boundary, on the
  ray from ``u_c`` through ``u*``. ``u_c`` is the origin (no actuation) when it lies strictly inside
  the box, so the control keeps its direction as a vector (for a box symmetric about 0, as in the
  paper's examples, both readings coincide); otherwise ``u_c`` is the box's centre, because scaling
  toward a corner or face of the box would collapse every control that leaves the box through that
  face to the origin (``s = 0``). A non-finite ``u*`` is clipped per axis (its direction is undefined).

The compiled kernels call :func:`scale_into_box`; :func:`saturate` is the numpy reference. Both
compute ``s`` and ``u`` with the same operations in the same order, so they agree to the last digit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: The values of ``solver.saturation``.
SATURATIONS = ("per_axis", "scale")


def kernel_dependencies(mode: str) -> tuple[str, ...]:
    """Files a generated kernel module imports from for ``mode`` (part of its cache key): this one for ``scale``."""
    return (__file__,) if mode == "scale" else ()


def scale_center(u_lower: np.ndarray, u_upper: np.ndarray) -> np.ndarray:
    """The centre ``u_c`` of ``scale`` saturation, shape (m,): 0 if strictly inside the box, else the box centre."""
    lo, hi = np.asarray(u_lower, dtype=float), np.asarray(u_upper, dtype=float)
    if np.all(lo < 0.0) and np.all(hi > 0.0):
        return np.zeros_like(lo)
    return 0.5 * (lo + hi)


@njit(cache=True)
def scale_into_box(u, lo, hi, c):
    """In place: ``u <- c + s (u - c)`` with the largest ``s in (0, 1]`` that keeps ``u`` in ``[lo, hi]``.

    Parameters
    ----------
    u : (m,) the unsaturated control on entry, the saturated one on return
    lo, hi, c : (m,) the box and the scaling centre (strictly inside or at the box centre)
    """
    m = u.shape[0]
    finite = True
    for j in range(m):
        if not np.isfinite(u[j]):
            finite = False
    if not finite:
        for j in range(m):
            u[j] = min(max(u[j], lo[j]), hi[j])
        return
    s = 1.0
    for j in range(m):
        d = u[j] - c[j]
        if u[j] > hi[j]:
            s = min(s, (hi[j] - c[j]) / d)
        elif u[j] < lo[j]:
            s = min(s, (lo[j] - c[j]) / d)
    if s < 1.0:
        for j in range(m):
            # the clip only absorbs round-off of the component that sets s
            u[j] = min(max(c[j] + s * (u[j] - c[j]), lo[j]), hi[j])


def saturate(u_raw: np.ndarray, u_lower: np.ndarray, u_upper: np.ndarray, mode: str) -> np.ndarray:
    """Saturated controls of ``u_raw`` (N, m) or (m,) under ``mode``; the numpy reference of the kernels."""
    lo, hi = np.asarray(u_lower, dtype=float), np.asarray(u_upper, dtype=float)
    if mode == "per_axis":
        return np.clip(u_raw, lo, hi)
    if mode != "scale":
        raise ValueError(f"unknown saturation {mode!r}; expected one of {', '.join(SATURATIONS)}")
    u = np.array(u_raw, dtype=float)
    c = scale_center(lo, hi)
    d = u - c
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(u > hi, (hi - c) / d, np.where(u < lo, (lo - c) / d, 1.0))
        s = np.minimum(np.min(ratio, axis=-1, keepdims=True), 1.0)
        scaled = np.minimum(np.maximum(c + s * d, lo), hi)
    finite = np.all(np.isfinite(u), axis=-1, keepdims=True)
    return np.where(finite, np.where(s < 1.0, scaled, u), np.clip(u, lo, hi))
