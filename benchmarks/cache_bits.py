"""Do freshly compiled kernels and the same kernels loaded from numba's cache give the same bits?

    python -m benchmarks.cache_bits          # table
    python -m benchmarks.cache_bits --json   # {"alone": ..., "block": ..., "full block": ...}

Runs one computation in two new processes that share an empty ``NUMBA_CACHE_DIR``: the first
compiles the kernels (and writes the cache), the second loads them. The computation: 100 control
steps, tethered, light turbulence, a held command, from a start the first process writes for the
second, of each of the three compiled forms of the ROS2 step (``physics.lanes``): four simulations
alone (``sim.advance``: a block of one lane, the width fixed at one), the four as one block
(``sim.advance_block``, the run-time width) and a full block of ``BLOCK_LANES`` (the width fixed at
that). Prints the largest difference of each result. About 2.5 minutes (the first process compiles).
All are 0 (``tests/physics/test_cache_bits.py``) since the kernels compile without value-changing
fast-math flags (``physics.params.FASTMATH``); with them, the block kernels differed by 9.66e-14.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

STEPS = 100  # control steps
COMMAND = (0.5, -0.3, 21.0)  # N, a held thrust vector near hover
KERNELS = {"alone": "sim.advance (width one)", "block": "sim.advance_block, 4 lanes (run-time width)",
           "full block": "sim.advance_block, BLOCK_LANES lanes (fixed width)"}


def compute(inputs: Path, out: Path) -> None:
    """The computation (run in a worker process): writes ``inputs`` if missing, else reads them."""
    from tmav_gym import sim
    from tmav_gym.envs import TetheredHoverVectorEnv

    n_env = sim.BLOCK_LANES
    env = TetheredHoverVectorEnv(num_envs=n_env, turbulence="light", wind="random")
    batch, s = env._batch, env._batch.s
    if not inputs.exists():
        env.reset(seed=100)
        np.savez(inputs, states=batch.states, winds=batch.winds, gusts=batch.gusts)
    start = np.load(inputs)
    winds, gusts = start["winds"], start["gusts"]
    results = {key: start["states"].copy() for key in KERNELS}
    cmd = np.tile(COMMAND, (n_env, 1))
    for k in range(STEPS):
        t = np.full(n_env, k * s.ctrl_dt)
        for key, lanes in (("block", 4), ("full block", n_env)):
            new = results[key].copy()
            sim.advance_block(results[key], cmd, t, 0, lanes, s.h, s.n_substeps, s.p, s.c, winds, gusts, s.n,
                              s.integrator, s.accurate_substeps, None, new)
            results[key] = new
        for i in range(4):
            results["alone"][i] = sim.advance(results["alone"][i], cmd[i], t[i], s.h, s.n_substeps, s.p, s.c,
                                              winds[i], gusts[i], s.n, s.integrator, s.accurate_substeps)
    np.savez(out, **{key: (v if key == "full block" else v[:4]) for key, v in results.items()})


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
    if "--json" in sys.argv[1:]:
        print(json.dumps(differences))
        return
    print(f"{STEPS} control steps; largest difference, freshly compiled against cache-loaded kernels:")
    for key, what in KERNELS.items():
        print(f"  {what}: {differences[key]:.3g}")


if __name__ == "__main__":
    main()
