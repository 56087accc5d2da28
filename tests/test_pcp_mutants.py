"""Properties of eq. 11 / 12 that mutants of ``pcp.py`` left unchecked (mutmut 3.10 at 3fd5521, issue 31).

- The two degeneracy tests agree: ``is_degenerate`` says a line is degenerate exactly when eq. 12
  (``pcp_parameter``) refuses it, the planner's own check (``gap @ gap <= DEGENERATE_LENGTH**2``) being
  the latter's. Checked on both sides of the threshold, at it (``|z_d - z_ref| = 1e-12`` exactly, where
  ``1e-12 * 1e-12`` is the double ``DEGENERATE_LENGTH**2``), and for a target one full turn of heading
  away from the reference (the same heading: a degenerate line once the angle is wrapped).
- Eq. 12 with ``angles`` and the default ``near=None`` reads the angle from the reference (``v0 = 0``):
  on a line across the +-pi seam, short enough that no point is more than pi from the reference,
  eq. 12 inverts eq. 11 (round trip).

Survivors found equivalent are in docs/mutation/pcp.triage.md.
"""

import numpy as np
import pytest

from vmcdp_cli.model.pcp import DEGENERATE_LENGTH, is_degenerate, pcp_parameter, pcp_point


def _refused(ref, target, angles=()):
    try:
        pcp_parameter(np.zeros((1, ref.size)), ref, target, angles)
    except ValueError:
        return True
    return False


def _lengths_around_the_threshold():
    below, above = [], []
    lo = hi = DEGENERATE_LENGTH
    for _ in range(3):
        lo, hi = np.nextafter(lo, 0.0), np.nextafter(hi, 1.0)
        below.append(float(lo))
        above.append(float(hi))
    return below[::-1] + [DEGENERATE_LENGTH] + above + [0.0, 1e-13, 1e-11, 1.0]


@pytest.mark.parametrize("length", _lengths_around_the_threshold())
@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, -1.0), (0.6, 0.8)])
def test_is_degenerate_agrees_with_eq12_refusing_the_line(length, direction):
    ref = np.zeros(2)
    target = length * np.asarray(direction)
    assert is_degenerate(ref, target) == _refused(ref, target)


def test_a_line_exactly_at_the_threshold_is_refused_by_both():
    # 1e-12 along an axis: the norm is exactly DEGENERATE_LENGTH and the squared length exactly its square.
    ref, target = np.zeros(2), np.array([DEGENERATE_LENGTH, 0.0])
    assert float(target @ target) == DEGENERATE_LENGTH**2
    assert is_degenerate(ref, target)
    assert _refused(ref, target)


@pytest.mark.parametrize(
    ("heading_ref", "heading_target"),
    [(np.pi, -np.pi), (0.3, 0.3 + 2.0 * np.pi), (-3.0, -3.0 + 2.0 * np.pi)],
)
def test_a_full_turn_of_heading_is_a_degenerate_line(heading_ref, heading_target):
    ref = np.array([0.5, heading_ref])
    target = np.array([0.5, heading_target])
    assert is_degenerate(ref, target, angles=(1,))
    assert _refused(ref, target, angles=(1,))
    # Read as a plain coordinate the same pair is a line of length 2 pi.
    assert not is_degenerate(ref, target)
    assert not _refused(ref, target)


@pytest.mark.parametrize(("heading_ref", "heading_target"), [(3.0, -3.0), (-2.9, 2.8), (0.2, 1.2)])
def test_eq12_with_angles_and_no_near_inverts_eq11(heading_ref, heading_target):
    # The line's heading part is wrap(target - ref), under pi/2 here, so every point with v in
    # [-0.5, 1.5] lies within pi of the reference's heading, which near=None reads it from.
    ref = np.array([1.0, heading_ref, -0.5])
    target = np.array([2.0, heading_target, 0.5])
    v = np.linspace(-0.5, 1.5, 41)
    points = pcp_point(v, ref, target, angles=(1,))
    assert np.all(np.abs(points[:, 1]) <= np.pi)  # eq. 11 wraps the heading back
    np.testing.assert_allclose(pcp_parameter(points, ref, target, angles=(1,)), v, rtol=0, atol=1e-12)
