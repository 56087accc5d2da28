"""Properties of :class:`~vmcdp_cli.model.grid.Grid` that the mutants of ``grid.py`` left untested (issue 31).

Periodic wrapping, the factory's checks, the inside slack, the stencil of points outside the box and
:meth:`Grid.unrolled` against a brute-force reading of its docstring (docs/mutation/grid.triage.md lists
which mutant each test kills). numpy only: the mutation run calls these once per mutant.
"""

import numpy as np
import pytest

from vmcdp_cli.model.grid import INSIDE_SLACK, TWO_PI, Grid


def _angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| measured the short way round the circle, same shape as ``a - b``."""
    return np.abs(np.mod(a - b + np.pi, TWO_PI) - np.pi)


# ------------------------------------------------------------------ factory
def test_factory_accepts_two_nodes_and_rejects_a_flat_or_two_dimensional_box():
    """The refusals are the API's words, whole (a library user reads them; the config layer names the field first)."""
    two = Grid.uniform([0.0], [1.0], 2)
    assert two.nodes == (2,)
    # two nodes: linear interpolation between the end values
    np.testing.assert_allclose(two.interpolate(np.array([1.0, 3.0]), np.array([[0.25]])), [1.5], atol=1e-15)
    with pytest.raises(ValueError, match=r"^upper must exceed lower on every axis$"):
        Grid.uniform([0.0, 0.0], [1.0, 0.0], 3)  # zero width on one axis
    with pytest.raises(ValueError, match=r"^lower and upper must be 1-D and of equal length$"):
        Grid.uniform([[0.0, 0.0]], [[1.0, 1.0]], 3)  # equal shapes, but not 1-D
    with pytest.raises(ValueError, match=r"^lower and upper must be 1-D and of equal length$"):
        Grid.uniform([0.0, 0.0], [1.0, 1.0, 1.0], 3)
    with pytest.raises(ValueError, match=r"^every axis needs at least 2 nodes$"):
        Grid.uniform([0.0], [1.0], 1)


def test_both_corners_of_the_box_are_read_only():
    g = Grid.uniform([0.0, -np.pi], [1.0, np.pi], [3, 5], angles=(1,))
    for corner in (g.lower, g.upper):
        with pytest.raises(ValueError):
            corner[0] = 5.0


@pytest.mark.parametrize("lower, upper", [(0, TWO_PI), (-TWO_PI, 0)])
def test_integer_corners_give_the_grid_of_float_corners_including_its_unrolled_copy(lower, upper):
    """A corner given as a Python int (``0``) builds the same periodic grid as ``0.0``."""
    ref = Grid.uniform(float(lower), float(upper), 7, angles=(0,))
    g = Grid.uniform(lower, upper, 7, angles=(0,))
    assert g.periodic == ref.periodic == (0,)
    np.testing.assert_array_equal(g.points(), ref.points())
    wide, source = g.unrolled()
    ref_wide, ref_source = ref.unrolled()
    np.testing.assert_array_equal(wide.points(), ref_wide.points())
    np.testing.assert_array_equal(source, ref_source)


# ------------------------------------------------------------------ wrapping
@pytest.mark.parametrize("lower", [-1.0, -np.pi, 0.3])
def test_wrap_puts_periodic_coordinates_into_one_turn_from_lower_and_keeps_the_angle(lower, rng):
    g = Grid.uniform([lower, 0.0], [lower + TWO_PI, 1.0], [9, 3], angles=(0,))
    assert g.periodic == (0,)
    z = np.stack([rng.uniform(-20.0, 20.0, 300), rng.uniform(-2.0, 3.0, 300)], -1)
    w = g.wrap(z)
    assert w.shape == z.shape
    assert np.all((w[:, 0] >= lower) & (w[:, 0] < lower + TWO_PI))
    np.testing.assert_allclose(_angle_gap(w[:, 0], z[:, 0]), 0.0, atol=1e-12)
    np.testing.assert_array_equal(w[:, 1], z[:, 1])  # the ordinary axis is left alone
    assert np.all(g.contains(z) == ((z[:, 1] >= -1e-9) & (z[:, 1] <= 1.0 + 1e-9)))
    # integer coordinates wrap like the same floats
    zi = np.array([[4, 0], [-7, 1], [13, 0]])
    np.testing.assert_array_equal(g.wrap(zi), g.wrap(zi.astype(float)))
    # the periodic interpolant is the same one turn on
    table = rng.normal(size=g.nodes)
    table[-1] = table[0]
    np.testing.assert_allclose(
        g.interpolate(table.ravel(), z), g.interpolate(table.ravel(), z + [TWO_PI, 0.0]), atol=1e-12
    )


# ------------------------------------------------------------------ inside slack
@pytest.mark.parametrize("span", [0.01, 100.0])
def test_the_inside_slack_is_a_fraction_of_one_cell(span):
    """``INSIDE_SLACK`` is in units of one cell: spacings far from 1 tell a per-cell slack from an absolute one."""
    g = Grid.uniform([0.0], [span], 101)
    h = g.spacing[0]
    for sign, edge in ((-1.0, g.lower[0]), (1.0, g.upper[0])):
        assert g.contains(np.array([[edge + sign * 0.5 * INSIDE_SLACK * h]]))[0]
        assert not g.contains(np.array([[edge + sign * 2.0 * INSIDE_SLACK * h]]))[0]
    # a point exactly at the slack's edge still counts as inside
    slack = INSIDE_SLACK * g.spacing
    assert g.contains((g.lower - slack)[None, :])[0]
    assert g.contains((g.upper + slack)[None, :])[0]


# ------------------------------------------------------------------ stencil outside the box
def test_stencil_of_points_outside_has_valid_corners_and_convex_weights(rng):
    """The stencil's promise holds outside the box too: indices in range, weights >= 0 summing to one
    (those of the nearest cell, clamped to its boundary)."""
    g = Grid.uniform([0.0, -1.0], [1.0, 1.0], [4, 5])
    z = np.concatenate(
        [
            rng.uniform(-5.0, 6.0, (300, 2)),
            [[-0.01, 0.0], [1.01, 0.0], [0.5, -3.0], [0.5, 9.0], [-10.0, -10.0], [10.0, 10.0]],
        ]
    )
    index, weight, inside = g.stencil(z)
    assert (~inside).sum() > 200
    assert index.min() >= 0 and index.max() < g.size
    assert (weight >= 0.0).all()
    np.testing.assert_allclose(weight.sum(axis=-1), 1.0, atol=1e-14)
    # the weighted corners are the box point nearest to z (the clamp of z into the box)
    corner_points = g.points()[index]
    np.testing.assert_allclose(
        np.sum(corner_points * weight[..., None], axis=1), np.clip(z, g.lower, g.upper), atol=1e-12
    )


# ------------------------------------------------------------------ unrolled
def _unrolled_cases():
    return [
        Grid.uniform([0.0, -np.pi], [1.0, np.pi], [3, 7], angles=(1,)),  # periodic last axis
        Grid.uniform([-1.0, 0.0, 2.0], [TWO_PI - 1.0, 1.0, 3.0], [5, 4, 3], angles=(0,)),  # periodic first axis
        Grid.uniform([0.0, 0.5], [TWO_PI, 0.5 + TWO_PI], [4, 6], angles=(0, 1)),  # two periodic axes
        Grid.uniform([0.0, 0.0], [1.0, 2.0], [3, 4]),  # none periodic: the same grid
    ]


@pytest.mark.parametrize("case", range(4))
def test_unrolled_grid_spans_three_turns_at_the_same_spacing_and_its_middle_turn_is_this_grid(case, rng):
    g = _unrolled_cases()[case]
    wide, source = g.unrolled()
    # the promised shape of the unrolled grid, axis by axis
    for a in range(g.ndim):
        if a in g.periodic:
            assert wide.nodes[a] == 3 * (g.nodes[a] - 1) + 1
            assert wide.lower[a] == pytest.approx(g.lower[a] - TWO_PI, abs=1e-12)
            assert wide.upper[a] == pytest.approx(g.upper[a] + TWO_PI, abs=1e-12)
        else:
            assert wide.nodes[a] == g.nodes[a]
            assert wide.lower[a] == g.lower[a] and wide.upper[a] == g.upper[a]
    assert wide.periodic == ()
    np.testing.assert_allclose(wide.spacing, g.spacing, rtol=1e-13)
    assert source.shape == (wide.size,) and source.dtype == np.int64
    assert source.min() >= 0 and source.max() < g.size
    # brute force: the source node stands for the same point (angles compared round the circle)
    here, there = wide.points(), g.points()[source]
    for a in range(g.ndim):
        gap = _angle_gap(here[:, a], there[:, a]) if a in g.periodic else np.abs(here[:, a] - there[:, a])
        np.testing.assert_allclose(gap, 0.0, atol=1e-9)
    # the middle turn is this grid node for node, for any table (seam values need not agree)
    table = rng.normal(size=g.size)
    middle = tuple(slice(n - 1, 2 * n - 1) if a in g.periodic else slice(None) for a, n in enumerate(g.nodes))
    np.testing.assert_array_equal(table[source].reshape(wide.nodes)[middle], table.reshape(g.nodes))


@pytest.mark.parametrize("case", range(4))
def test_unrolled_interpolant_is_the_periodic_one_within_a_turn_of_the_range(case, rng):
    g = _unrolled_cases()[case]
    wide, source = g.unrolled()
    table = rng.normal(size=g.nodes)
    for a in g.periodic:  # a table on a periodic grid has one value per angle: seam nodes agree
        np.moveaxis(table, a, 0)[-1] = np.moveaxis(table, a, 0)[0]
    flat = table.ravel()
    z = wide.lower + rng.random((400, g.ndim)) * (wide.upper - wide.lower)
    np.testing.assert_allclose(wide.interpolate(flat[source], z), g.interpolate(flat, z), rtol=0, atol=1e-12)


def test_unrolled_range_minima_across_the_seam_see_the_nodes_of_both_pieces(rng):
    """Every window of consecutive unrolled nodes holds exactly the periodic nodes whose angles it covers."""
    g = Grid.uniform([-np.pi], [np.pi], 9, angles=(0,))
    wide, source = g.unrolled()
    table = rng.normal(size=g.size)
    table[-1] = table[0]
    theta = g.axes[0]
    for start in range(wide.size - 4):
        window = slice(start, start + 4)
        lo, hi = wide.axes[0][start], wide.axes[0][start + 3]
        # brute force: periodic nodes whose angle lies in [lo, hi] modulo 2 pi
        covered = [
            i for i in range(g.size) if any(lo - 1e-9 <= theta[i] + k * TWO_PI <= hi + 1e-9 for k in (-2, -1, 0, 1, 2))
        ]
        assert table[source[window]].min() == table[covered].min()
