"""Views of ``physics.views``: borrowed (the same memory without reference counting) and flat
(the reshapes of a C-contiguous array without a call)."""

import numpy as np
import pytest
from numba import njit

from tmav_gym.physics.views import borrowed, flat_view, keep_alive, rows_view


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


@njit(cache=False)
def _flat_and_rows(a):
    f = flat_view(a)
    r = rows_view(a)
    f[1] = -1.0  # the same memory as a
    return f.shape[0], r.shape[0], r.shape[1], f.copy(), r.copy()


def test_flat_and_rows_views_are_the_reshapes_of_a_c_contiguous_array():
    a = np.arange(24.0).reshape(2, 3, 4)
    want_flat = a.reshape(a.size).copy()
    want_flat[1] = -1.0
    n, rows, cols, f, r = _flat_and_rows(a)
    assert (n, rows, cols) == (24, 2, 12)
    assert np.array_equal(f, want_flat) and np.array_equal(r, want_flat.reshape(2, 12))
    assert a.reshape(a.size)[1] == -1.0


def test_flat_views_refuse_an_array_that_is_not_c_contiguous():
    import numba

    with pytest.raises(numba.core.errors.TypingError):
        _flat_and_rows(np.zeros((4, 6))[:, ::2])
