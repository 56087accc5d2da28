"""The virtual-motion-camouflage (VMC) line and its path control parameter (PCP).

Eq. 11 maps a PCP ``v`` to the planning point ``z(v) = z_ref + v (z_d - z_ref)``;
eq. 12 projects a point back, ``v(z) = <z - z_ref, z_d - z_ref> / |z_d - z_ref|^2``.
For points on the line the two are inverse to each other; for points off it,
eq. 12 is the orthogonal projection onto the line.

Angles (issue 19): for the planning coordinates listed in ``angles`` the line's
direction is the wrapped difference ``wrap(z_d - z_ref)``, so the line takes the
short way round, and its points are wrapped back to (-pi, pi]. Eq. 12 then reads an
angle component of ``z - z_ref`` unwrapped along the line: as the PCP ``v0`` of the
node the point is near plus the wrapped offset from that node's point,
``v0 a + wrap(z - (z_ref + v0 a))`` with ``a`` the direction.
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.systems.base import wrap_angle

#: A line shorter than this is degenerate: the reference state sits at the target.
DEGENERATE_LENGTH = 1e-12


def line_direction(reference_state: np.ndarray, target: np.ndarray, angles: tuple[int, ...] = ()) -> np.ndarray:
    """``z_d - z_ref`` with the ``angles`` components wrapped to (-pi, pi], shape (k,)."""
    axis = np.asarray(target, dtype=float) - np.asarray(reference_state, dtype=float)
    if angles:
        axis = axis.copy()
        axis[list(angles)] = wrap_angle(axis[list(angles)])
    return axis


def pcp_point(
    v: np.ndarray, reference_state: np.ndarray, target: np.ndarray, angles: tuple[int, ...] = ()
) -> np.ndarray:
    """Eq. 11. ``v`` of shape (K,) to points of shape (K, k); ``angles`` wrapped (module docstring)."""
    v = np.asarray(v, dtype=float)
    ref = np.asarray(reference_state, dtype=float)
    points = ref + v[..., None] * line_direction(ref, target, angles)
    if angles:
        points[..., list(angles)] = wrap_angle(points[..., list(angles)])
    return points


def pcp_parameter(
    z: np.ndarray, reference_state: np.ndarray, target: np.ndarray, angles: tuple[int, ...] = (),
    near: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """Eq. 12. Points ``z`` of shape (K, k) to PCP values of shape (K,).

    With ``angles``, ``near`` (K,) are the PCP values the points lie near (the nodes they stepped
    from); angle components are read unwrapped along the line from there (module docstring).
    """
    ref = np.asarray(reference_state, dtype=float)
    axis = line_direction(ref, target, angles)
    length2 = float(axis @ axis)
    if length2 <= DEGENERATE_LENGTH**2:
        raise ValueError("degenerate VMC line: the reference state coincides with the target")
    offset = np.asarray(z, dtype=float) - ref
    if angles:
        a = list(angles)
        v0 = np.zeros(offset.shape[:-1]) if near is None else np.asarray(near, dtype=float)
        along = v0[..., None] * axis[a]
        offset = offset.copy()
        offset[..., a] = along + wrap_angle(np.asarray(z, dtype=float)[..., a] - (ref[a] + along))
    return offset @ axis / length2


def is_degenerate(reference_state: np.ndarray, target: np.ndarray, angles: tuple[int, ...] = ()) -> bool:
    """Whether the VMC line from ``reference_state`` to ``target`` has (numerically) zero length."""
    return float(np.linalg.norm(line_direction(reference_state, target, angles))) <= DEGENERATE_LENGTH
