"""Env-steps per second of the winch env beside the fixed-length env, batched, in one run.

    python -m benchmarks.winch_speed            # 1,024 and 64 envs, about a minute after compiling
    python -m benchmarks.winch_speed --quick    # shorter runs

Both envs are ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` on the same
episodes: ``TetheredWindRejection-v0`` (the fixed 10 m tether) and ``TetheredWinchWindRejection-v0``
(the same seeds: the same winds, targets and starts, with the drum on the length law). Residual mode,
zero actions (the paper's law; the winch env's drum follows its length law). After a warm-up each env
runs for a fixed time, the two alternating, ``REPEATS`` times, so machine load falls on both alike;
printed: the median rates and their ratio (winch / fixed).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import tmav_gym  # noqa: F401  (registers the ids)

IDS = {"fixed": "TetheredWindRejection-v0", "winch": "TetheredWinchWindRejection-v0"}
REPEATS = 5
SECONDS = 2.0  # per measurement
WARMUP_STEPS = 5


def _rate(env, action: np.ndarray, seconds: float) -> float:
    """Env-steps per second of batch steps over about ``seconds``."""
    n = 0
    t0 = time.perf_counter()
    while True:
        env.step(action)
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n * action.shape[0] / dt


def measure(num_envs: int, seconds: float, repeats: int) -> dict[str, float]:
    """Median env-steps/s of each env at ``num_envs``."""
    envs, actions = {}, {}
    for name, env_id in IDS.items():
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                           action_mode="residual")
        env.reset(seed=0)
        actions[name] = np.zeros(env.action_space.shape)
        for _ in range(WARMUP_STEPS):
            env.step(actions[name])
        envs[name] = env
    rates = {name: [] for name in IDS}
    for _ in range(repeats):
        for name, env in envs.items():
            rates[name].append(_rate(env, actions[name], seconds))
    for env in envs.values():
        env.close()
    return {name: float(np.median(r)) for name, r in rates.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 64])
    args = ap.parse_args(argv)
    seconds, repeats = (0.5, 3) if args.quick else (SECONDS, REPEATS)
    print(f"{'envs':>6} {'fixed env-steps/s':>18} {'winch env-steps/s':>18} {'winch / fixed':>14}")
    for n in args.sizes:
        r = measure(n, seconds, repeats)
        print(f"{n:>6} {r['fixed']:>18,.0f} {r['winch']:>18,.0f} {r['winch'] / r['fixed']:>14.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
