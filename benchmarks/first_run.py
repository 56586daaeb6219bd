"""How long a new user waits for the first env step: the first run from an empty kernel cache.

    python -m benchmarks.first_run

In a new process with an empty ``NUMBA_CACHE_DIR`` (so numba compiles every kernel it needs, as on
a fresh install): ``import tmav_gym``, ``gymnasium.make`` + reset + one step, then
``gymnasium.make_vec(..., num_envs=64)`` + reset + one step; then the same again in a second
process on the cache the first one wrote. Prints the wall time of each part, and the process's CPU
time ("cpu"): compiling runs on one thread, so on a machine busy with other work the CPU time is
close to what the wall time would be on a quiet one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

WORKER = """
import json, time
t0 = time.perf_counter()
import gymnasium as gym, numpy as np
import tmav_gym
t_import = time.perf_counter()
env = gym.make("TetheredHover-v0"); env.reset(seed=0); env.step(np.zeros(3))
t_single = time.perf_counter()
vec = gym.make_vec("TetheredHover-v0", num_envs=64, vectorization_mode="vector_entry_point")
vec.reset(seed=0); vec.step(np.zeros((64, 3)))
t_vec = time.perf_counter()
print(json.dumps({"import": t_import - t0, "single env": t_single - t_import, "64 envs": t_vec - t_single,
                  "total": t_vec - t0, "cpu": time.process_time()}))
"""


def first_runs() -> dict[str, dict[str, float]]:
    """Seconds of each part, from an empty cache ("empty cache") and from the cache it wrote ("warm")."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        for name in ("empty cache", "warm cache"):
            proc = subprocess.run([sys.executable, "-c", WORKER], env=env, check=True, capture_output=True, text=True,
                                  cwd=Path(__file__).resolve().parents[1])
            out[name] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    runs = first_runs()
    parts = list(next(iter(runs.values())))
    print(f"{'seconds':<14}" + "".join(f"{p:>12}" for p in parts))
    for name, times in runs.items():
        print(f"{name:<14}" + "".join(f"{times[p]:>12.1f}" for p in parts))


if __name__ == "__main__":
    main()
