"""Kernels compiled in this process and the same kernels loaded from numba's cache give the same bits."""

import pytest

from benchmarks.cache_bits import largest_differences


@pytest.mark.slow
def test_freshly_compiled_and_cache_loaded_kernels_give_the_same_bits():
    # two new processes on an empty NUMBA_CACHE_DIR: the first compiles, the second loads; with
    # value-changing fast-math flags the two differed by 1e-13 after 100 control steps
    differences = largest_differences()
    assert differences == {"block": 0.0, "alone": 0.0}
