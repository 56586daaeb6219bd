"""Kernels compiled in this process and the same kernels loaded from numba's cache give the same bits."""

import json
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.slow
def test_freshly_compiled_and_cache_loaded_kernels_give_the_same_bits():
    # two new processes on an empty NUMBA_CACHE_DIR (the benchmark script, run as a program): the first
    # compiles, the second loads; with value-changing fast-math flags the two differed by 1e-13
    # after 100 control steps
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-m", "benchmarks.cache_bits", "--json"], check=True, capture_output=True,
                         text=True, cwd=root)
    differences = json.loads(out.stdout.strip().splitlines()[-1])
    assert differences == {"alone": 0.0, "block": 0.0, "full block": 0.0}
