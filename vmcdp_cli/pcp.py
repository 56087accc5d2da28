"""The virtual-motion-camouflage (VMC) line and its path control parameter (PCP).

Eq. 11 maps a PCP ``v`` to the planning point ``z(v) = z_ref + v (z_d - z_ref)``;
eq. 12 projects a point back, ``v(z) = <z - z_ref, z_d - z_ref> / |z_d - z_ref|^2``.
For points on the line the two are inverse to each other; for points off it,
eq. 12 is the orthogonal projection onto the line.
"""

from __future__ import annotations

import numpy as np

#: A line shorter than this is degenerate: the reference state sits at the target.
DEGENERATE_LENGTH = 1e-12


def pcp_point(v: np.ndarray, reference_state: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Eq. 11. ``v`` of shape (K,) to points of shape (K, k)."""
    v = np.asarray(v, dtype=float)
    ref = np.asarray(reference_state, dtype=float)
    return ref + v[..., None] * (np.asarray(target, dtype=float) - ref)


def pcp_parameter(z: np.ndarray, reference_state: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Eq. 12. Points ``z`` of shape (K, k) to PCP values of shape (K,)."""
    ref = np.asarray(reference_state, dtype=float)
    axis = np.asarray(target, dtype=float) - ref
    length2 = float(axis @ axis)
    if length2 <= DEGENERATE_LENGTH**2:
        raise ValueError("degenerate VMC line: the reference state coincides with the target")
    return (np.asarray(z, dtype=float) - ref) @ axis / length2


def is_degenerate(reference_state: np.ndarray, target: np.ndarray) -> bool:
    """Whether the VMC line from ``reference_state`` to ``target`` has (numerically) zero length."""
    return float(np.linalg.norm(np.asarray(target, float) - np.asarray(reference_state, float))) <= DEGENERATE_LENGTH
