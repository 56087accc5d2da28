"""The compiled angle wrap of every kernel, bit for bit :func:`vmcdp_cli.model.systems.base.wrap_angle`.

``wrap_angle`` is ``np.mod(a + pi, 2 pi) - pi`` with ``-pi`` mapped to ``pi``. ``np.mod`` costs
a call to ``fmod`` (about 7 % of an Example 2 planning step, where every rollout step wraps a
heading error). For ``y = a + pi`` in ``(-2 pi, 2 pi)`` the result of ``np.mod(y, 2 pi)`` is
known exactly without it: ``fmod`` returns ``y`` itself there (it is exact), and numpy adds
``2 pi`` when the signs of ``y`` and ``2 pi`` differ. Every other ``y`` (and NaN) takes
``np.mod``, so the result is the same float in every case (tests check it).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TWO_PI = 2.0 * np.pi


@njit(cache=True)
def wrap(a):
    """``a`` wrapped to ``(-pi, pi]``, equal to ``wrap_angle(a)`` for every float ``a``."""
    y = a + np.pi
    if y >= 0.0 and y < _TWO_PI:  # -0.0 included: np.mod(-0.0, 2 pi) is +0.0, and -0.0 - pi == 0.0 - pi
        w = y - np.pi
    elif y < 0.0 and y > -_TWO_PI:
        w = (y + _TWO_PI) - np.pi
    else:
        w = np.mod(y, _TWO_PI) - np.pi
    return np.pi if w == -np.pi else w
