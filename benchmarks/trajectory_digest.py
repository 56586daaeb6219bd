"""A digest of every bit of a set of env trajectories: run it before and after a change to the
kernels to show that no trajectory moved.

    python -m benchmarks.trajectory_digest [--steps 300]

Single env and a batch of 64 (``vector_entry_point``), tethered and free, the fixed and the
accurate integrator, random actions from a fixed generator (with resets where episodes end); and the
winch's wind-rejection task (fixed integrator), random residuals on the paper's law and the drum's
length law.
Prints one SHA-256 per case over the observations, rewards, flags and the info arrays.

Compare digests from one machine: numba compiles for the host's CPU, so a digest can differ
between machines for the same code (the winch case did, between two x86-64 hosts, while the
others agreed).
"""

from __future__ import annotations

import argparse
import hashlib

import gymnasium as gym
import numpy as np

import tmav_gym  # noqa: F401  (registers the envs)

INFO_KEYS = ("rms_error", "tether_tension", "thrust_vector", "position_error", "wind")


def _update(h, *arrays) -> None:
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())


def _info_arrays(info: dict) -> list:
    return [info[k] for k in INFO_KEYS if k in info]


def single_digest(env_id: str, steps: int, **kw) -> str:
    env = gym.make(env_id, **kw)
    rng = np.random.default_rng(0)
    h = hashlib.sha256()
    obs, info = env.reset(seed=1)
    _update(h, obs, *_info_arrays(info))
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape) * 0.3)
        _update(h, obs, [r, term, trunc], *_info_arrays(info))
        if term or trunc:
            obs, info = env.reset()
            _update(h, obs)
    return h.hexdigest()[:16]


def batch_digest(env_id: str, steps: int, num_envs: int = 64, **kw) -> str:
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)
    rng = np.random.default_rng(0)
    h = hashlib.sha256()
    obs, info = vec.reset(seed=1)
    _update(h, obs)
    for _ in range(steps):
        obs, r, term, trunc, info = vec.step(rng.uniform(-1, 1, vec.action_space.shape) * 0.3)
        _update(h, obs, r, term, trunc, *_info_arrays(info))
    return h.hexdigest()[:16]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args(argv)
    for env_id in ("TetheredHover-v0", "FreeHover-v0"):
        for label, kw in (("fixed", {}), ("accurate", {"config": "configs/accurate.toml"})):
            if env_id == "FreeHover-v0" and label == "accurate":
                kw = {"config": "configs/accurate.toml", "tethered": False}
            steps = args.steps if label == "fixed" else args.steps // 10
            print(f"{env_id:<18}{label:<10}single {single_digest(env_id, steps, **kw)}  "
                  f"64 envs {batch_digest(env_id, steps, **kw)}")
    winch = "TetheredWinchWindRejection-v0"
    print(f"{winch:<30}single {single_digest(winch, args.steps, action_mode='residual')}  "
          f"64 envs {batch_digest(winch, args.steps, action_mode='residual')}")


if __name__ == "__main__":
    main()
