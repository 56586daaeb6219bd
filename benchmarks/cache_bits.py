"""Do freshly compiled kernels and the same kernels loaded from numba's cache give the same bits?

    python -m benchmarks.cache_bits

Runs one computation in two new processes that share an empty ``NUMBA_CACHE_DIR``: the first
compiles the kernels (and writes the cache), the second loads them. The computation: 100 control
steps of a 4-env block (``sim.advance_block``, the lane kernels) and of each env alone
(``sim.advance``, the one-state kernels), tethered, light turbulence, a held command, from a start
the first process writes for the second. Prints the largest difference of each result. About 2.5
minutes (the first process compiles). Both are 0 (``tests/physics/test_cache_bits.py``) since the
kernels compile without value-changing fast-math flags (``physics.params.FASTMATH``); with them,
the lane kernels differed by 9.66e-14 and the one-state kernels by 2.92e-13.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

STEPS = 100  # control steps
COMMAND = (0.5, -0.3, 21.0)  # N, a held thrust vector near hover


def compute(inputs: Path, out: Path) -> None:
    """The computation (run in a worker process): writes ``inputs`` if missing, else reads them."""
    from tmav_gym import sim
    from tmav_gym.envs import TetheredHoverVectorEnv

    env = TetheredHoverVectorEnv(num_envs=4, turbulence="light", wind="random")
    batch, s = env._batch, env._batch.s
    if not inputs.exists():
        env.reset(seed=100)
        np.savez(inputs, states=batch.states, winds=batch.winds, gusts=batch.gusts)
    start = np.load(inputs)
    winds, gusts = start["winds"], start["gusts"]
    block = start["states"].copy()
    alone = start["states"].copy()
    cmd = np.tile(COMMAND, (4, 1))
    for k in range(STEPS):
        t = np.full(4, k * s.ctrl_dt)
        new = np.empty_like(block)
        sim.advance_block(block, cmd, t, 0, 4, s.h, s.n_substeps, s.p, s.c, winds, gusts, s.n, s.integrator,
                          s.accurate_substeps, new)
        block = new
        alone = np.array([sim.advance(alone[i], cmd[i], t[i], s.h, s.n_substeps, s.p, s.c, winds[i], gusts[i], s.n,
                                      s.integrator, s.accurate_substeps) for i in range(4)])
    np.savez(out, block=block, alone=alone)


KERNELS = {"block": "sim.advance_block (lane kernels)", "alone": "sim.advance (one-state kernels)"}


def largest_differences() -> dict[str, float]:
    """Largest |freshly compiled - cache-loaded| of each result in ``KERNELS`` (two new processes)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        inputs = Path(tmp) / "inputs.npz"
        results = []
        for name in ("compiled", "cached"):
            out = Path(tmp) / f"{name}.npz"
            subprocess.run([sys.executable, "-m", "benchmarks.cache_bits", "--worker", str(inputs), str(out)],
                           env=env, check=True, cwd=Path(__file__).resolve().parents[1])
            results.append(np.load(out))
        fresh, cached = results
        return {key: float(np.abs(fresh[key] - cached[key]).max()) for key in KERNELS}


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--worker":
        compute(Path(sys.argv[2]), Path(sys.argv[3]))
        return
    differences = largest_differences()
    print(f"{STEPS} control steps, 4 envs; largest difference, freshly compiled against cache-loaded kernels:")
    for key, what in KERNELS.items():
        print(f"  {what}: {differences[key]:.3g}")


if __name__ == "__main__":
    main()
