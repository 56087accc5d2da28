"""Nearest-node queries of :class:`~vmcdp_cli.model.grid.Grid` against a brute-force search written here.

Added for mutants that survived ``mutmut`` (docs/testing.md): the clamp of points outside
the box to the boundary nodes, and the integer type of the flat index.
"""

import numpy as np

from vmcdp_cli.model.grid import Grid


def _brute_nearest(grid: Grid, z: np.ndarray) -> np.ndarray:
    """Index of the node at the smallest Euclidean distance, by a search over all nodes (random
    points are never exactly half-way, so there are no ties)."""
    pts = grid.points()
    return np.argmin(np.sum((pts[None, :, :] - z[:, None, :]) ** 2, axis=-1), axis=1)


def test_nearest_index_and_node_match_a_full_search_inside_and_outside_the_box(rng):
    grid = Grid.uniform([-1.0, 0.0, 2.0], [3.0, 1.0, 5.0], [5, 3, 4])
    width = grid.upper - grid.lower
    z = grid.lower - 0.6 * width + rng.random((400, 3)) * 2.2 * width  # about half of them outside
    assert (~grid.contains(z)).sum() > 100
    index = grid.nearest_index(z)
    assert np.issubdtype(index.dtype, np.integer)
    np.testing.assert_array_equal(index, _brute_nearest(grid, z))
    np.testing.assert_allclose(grid.nearest_node(z), grid.points()[index], atol=1e-12)


def test_points_beyond_the_box_clamp_to_the_boundary_nodes():
    grid = Grid.uniform([0.0, 0.0], [1.0, 2.0], [3, 5])
    far = np.array([[-10.0, -10.0], [10.0, 10.0], [-10.0, 10.0], [0.5, 10.0]])
    np.testing.assert_array_equal(grid.nearest_index(far), [0, 14, 4, 9])
    np.testing.assert_allclose(grid.nearest_node(far), [[0, 0], [1, 2], [0, 2], [0.5, 2]], atol=1e-15)
