"""Grid and interpolation properties."""

import numpy as np
import pytest

from vmcdp_cli.model.grid import Grid


def test_points_follow_flat_index_order():
    g = Grid.uniform([0, -1], [1, 1], [3, 5])
    pts = g.points()
    assert pts.shape == (15, 2)
    # C order: last axis fastest
    np.testing.assert_allclose(pts[1], [0.0, -0.5])
    np.testing.assert_allclose(pts[5], [0.5, -1.0])
    np.testing.assert_array_equal(g.nearest_index(pts), np.arange(15))


@pytest.mark.parametrize("dims", [1, 2, 3])
def test_interpolation_exact_on_multilinear_functions(dims, rng):
    """Property: multilinear interpolation reproduces any function affine in each coordinate."""
    g = Grid.uniform(-rng.random(dims) - 1, rng.random(dims) + 1, rng.integers(2, 7, dims))
    coef = rng.normal(size=dims + 1)
    cross = rng.normal()

    def f(z):
        out = coef[0] + z @ coef[1:]
        if dims >= 2:
            out = out + cross * z[..., 0] * z[..., 1]  # bilinear term: still exact
        return out

    table = f(g.points())
    z = g.lower + rng.random((500, dims)) * (g.upper - g.lower)
    np.testing.assert_allclose(g.interpolate(table, z), f(z), rtol=0, atol=1e-12)


def test_stencil_weights_are_a_partition_of_unity(rng):
    g = Grid.uniform([0, 0, 0], [1, 2, 3], [4, 5, 6])
    z = rng.random((200, 3)) * [1, 2, 3]
    idx, w, inside = g.stencil(z)
    assert idx.shape == (200, 8)
    assert inside.all()
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-14)
    assert idx.max() < g.size


def test_interpolation_at_nodes_returns_node_values(rng):
    g = Grid.uniform([-1, -1], [3, 3], 9)
    table = rng.normal(size=g.size)
    np.testing.assert_allclose(g.interpolate(table, g.points()), table, atol=1e-13)


def test_points_outside_get_the_outside_value():
    g = Grid.uniform([0.0], [1.0], 5)
    vals = g.interpolate(np.arange(5.0), np.array([[-0.1], [0.5], [1.2]]), outside=99.0)
    np.testing.assert_allclose(vals, [99.0, 2.0, 99.0])


def test_factory_rejects_bad_grids():
    with pytest.raises(ValueError):
        Grid.uniform([0], [1], 1)
    with pytest.raises(ValueError):
        Grid.uniform([1], [0], 3)


def test_grid_is_immutable():
    g = Grid.uniform([0], [1], 3)
    with pytest.raises(Exception):
        g.nodes = (4,)
    with pytest.raises(ValueError):
        g.lower[0] = 5.0
