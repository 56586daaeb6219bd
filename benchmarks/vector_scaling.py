"""Env-steps per second of the native batched env against Gymnasium's SyncVectorEnv, by batch size.

    python -m benchmarks.vector_scaling           # N = 1, 4, 16, 64, 256, 1024, about a minute
    python -m benchmarks.vector_scaling --busy    # then again with every core kept busy
    python -m benchmarks.vector_scaling --quick   # shorter runs

Both envs come from ``gymnasium.make_vec("TetheredHover-v0", num_envs=N)``: the native one with
``vectorization_mode="vector_entry_point"`` (``TetheredHoverVectorEnv``), the other with
``"sync"`` (a ``SyncVectorEnv`` of N single envs). Random actions in [-1, 1]; after a warm-up,
each env runs for a fixed time (at least one batch step, so SyncVectorEnv's slow large batches
stay short), the two alternating, ``REPEATS`` times; the median rate is printed. ``threads`` is
the numba thread count the native env's step had settled on at the end (``envs._threads``).
``--busy`` adds one process spinning per core for its table (stopped when it ends): a machine
shared with other work, where a step that waits for all numba threads waits for time slices.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import gymnasium as gym
import numba
import numpy as np

import tmav_gym  # noqa: F401  (registers the ids)

SIZES = (1, 4, 16, 64, 256, 1024)
REPEATS = 5
SECONDS = 0.4  # per measurement
WARMUP_STEPS = 5
# --busy's load: one core's worth each, until killed or orphaned (this process killed first)
SPIN = """
import os
parent = os.getppid()
while os.getppid() == parent:
    for _ in range(1_000_000):
        pass
"""


def _rate(env, actions: np.ndarray, seconds: float) -> float:
    """Env-steps per second of batch steps over about ``seconds``."""
    n = 0
    t0 = time.perf_counter()
    while True:
        env.step(actions[n % len(actions)])
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n * actions.shape[1] / dt


def measure(num_envs: int, seconds: float, repeats: int) -> tuple[float, float, int]:
    """(native, sync) median env-steps/s, and the native step's thread count at the end."""
    envs = [gym.make_vec("TetheredHover-v0", num_envs=num_envs, vectorization_mode=mode)
            for mode in ("vector_entry_point", "sync")]
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (8, num_envs, 3)).astype(np.float32)
    for env in envs:
        env.reset(seed=0)
        for k in range(WARMUP_STEPS):
            env.step(actions[k])
    rates = [[], []]
    for _ in range(repeats):
        for env, r in zip(envs, rates):
            r.append(_rate(env, actions, seconds))
    choice = envs[0].unwrapped._batch.threads
    serial_s, parallel_s = choice.mean
    threads = 1 if parallel_s is None or serial_s <= parallel_s else numba.get_num_threads()
    for env in envs:
        env.close()
    return float(np.median(rates[0])), float(np.median(rates[1])), threads


def table(seconds: float, repeats: int) -> None:
    print(f"{'N':>6}{'native':>12}{'sync':>12}{'ratio':>8}{'threads':>9}  (env-steps/s, median of {repeats})")
    for n in SIZES:
        native, sync, threads = measure(n, seconds, repeats)
        print(f"{n:>6}{native:>12.0f}{sync:>12.0f}{native / sync:>8.2f}{threads:>9}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--busy", action="store_true", help="also measure with one spinning process per core")
    ap.add_argument("--quick", action="store_true", help=f"{REPEATS} runs of 0.1 s instead of {SECONDS} s")
    args = ap.parse_args()
    seconds = 0.1 if args.quick else SECONDS
    cores = os.cpu_count() or 1
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, {cores} cores, numba {numba.__version__} with "
          f"{numba.get_num_threads()} threads")
    print(f"as found (load average {os.getloadavg()[0]:.1f}):")
    table(seconds, REPEATS)
    print(f"numba threading layer: {numba.threading_layer()}")
    if args.busy:
        load = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(cores)]
        try:
            print(f"with {cores} processes spinning:")
            table(seconds, REPEATS)
        finally:
            for p in load:
                p.kill()
                p.wait()


if __name__ == "__main__":
    main()
