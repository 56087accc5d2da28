"""Compiled helpers that replace a library call in the hot loops: each equals the call it replaces, bit for bit."""

import numpy as np

from vmcdp_cli.model.angles import wrap
from vmcdp_cli.model.systems.base import wrap_angle
from vmcdp_cli.model.systems.skid_steer import _coincide


def _edge_angles() -> np.ndarray:
    pi = np.pi
    specials = [0.0, -0.0, pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi, 1e-300, -1e-300, 1e300, -1e300,
                np.inf, -np.inf, np.nan, np.finfo(float).max, -np.finfo(float).max]  # fmt: skip
    near = []
    for c in (pi, -pi, 2 * pi - pi, -2 * pi - pi, 3 * pi, -3 * pi, 0.0):
        v = c
        for _ in range(4):  # a few floats either side of each boundary of the fast path
            v = np.nextafter(v, np.inf)
            near.append(v)
        v = c
        for _ in range(4):
            v = np.nextafter(v, -np.inf)
            near.append(v)
    return np.array(specials + near)


def test_wrap_equals_wrap_angle_bit_for_bit(rng):
    angles = np.concatenate([
        _edge_angles(), rng.uniform(-7.0, 7.0, 20000), rng.uniform(-1e4, 1e4, 5000), rng.normal(0.0, 1e-8, 2000),
    ])  # fmt: skip
    ours = np.array([wrap(a) for a in angles])
    expected = wrap_angle(angles)
    assert ours.tobytes() == expected.tobytes()  # the same floats, signed zeros and NaNs included


def test_coincide_equals_the_hypot_rule(rng):
    values = [0.0, -0.0, 1e-12, -1e-12, np.nextafter(1e-12, 0.0), 7e-13, 1e-13, 1e-300, 1.0, np.inf, -np.inf,
              np.nan, 5e-324]  # fmt: skip
    pairs = [(a, b) for a in values for b in values] + [tuple(p) for p in rng.normal(0.0, 1e-12, (5000, 2))]
    for dx, dy in pairs:
        assert _coincide(dx, dy) == bool(np.hypot(dx, dy) < 1e-12), (dx, dy)
