"""Borrowed views (``physics.views``): the same memory without reference counting."""

import numpy as np
from numba import njit

from tmav_gym.physics.views import borrowed, keep_alive


@njit(cache=False)
def _write_through(a, b):
    owned = (a, b, None, 2.5)
    va, vb, none, x = borrowed(owned)
    va[0, 1] = x  # writes reach the owner's memory
    vb[:] = va[1]
    out = (va.shape[0], va.shape[1], va.strides[0], vb.shape[0], none is None)
    keep_alive(owned)
    return out


@njit(cache=False)
def _borrowed_of_a_fresh_array(n):
    owned = (np.arange(n * 1.0), np.ones((2, n)))
    x, y = borrowed(owned)
    s = 0.0
    for k in range(n):  # the owners are alive until keep_alive below
        s += x[k] * y[1, k]
    keep_alive(owned)
    return s


def test_a_borrowed_view_is_the_same_memory_shape_and_strides():
    a = np.zeros((3, 4))
    b = np.zeros(4)
    a[1] = [1.0, 2.0, 3.0, 4.0]
    rows, cols, stride, nb, none = _write_through(a, b)
    assert (rows, cols, stride, nb, none) == (3, 4, 32, 4, True)
    assert a[0, 1] == 2.5 and np.array_equal(b, a[1])


def test_views_of_arrays_made_in_the_kernel_read_them_while_kept_alive():
    assert _borrowed_of_a_fresh_array(1000) == 999 * 1000 / 2
