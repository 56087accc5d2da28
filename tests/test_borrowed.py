"""borrowed(): an owner-less view of a parameter, used by the kernels' hot loops."""

import numpy as np
from numba import njit

from vmcdp_cli.planning.kernels.borrowed import borrowed


@njit
def _write_through_view(a, value):
    view = borrowed(a)
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            view[i, j] = value * (i + 1) + j
    return view.shape[0] * view.shape[1], view.strides[0], view.strides[1]


@njit
def _sum_rows_of_view(a):
    view = borrowed(a)
    total = 0.0
    for i in range(view.shape[0]):
        row = view[i]
        total += row.sum()
    return total


def test_a_borrowed_view_is_the_same_memory_shape_and_strides():
    a = np.zeros((3, 4))
    count, s0, s1 = _write_through_view(a, 10.0)
    assert (count, s0, s1) == (12, a.strides[0], a.strides[1])
    np.testing.assert_array_equal(a, 10.0 * np.arange(1, 4)[:, None] + np.arange(4)[None, :])


def test_a_borrowed_view_of_a_strided_parameter_reads_the_strided_elements():
    base = np.arange(24.0).reshape(4, 6)
    strided = base[::2, 1::2]  # not contiguous: the view must keep the strides
    assert _sum_rows_of_view(strided) == strided.sum()
