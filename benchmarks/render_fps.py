"""How fast the env renders: frames per second of ``render_mode="rgb_array"`` at 480 x 480, and
the env's steps per second without rendering, with a frame every step, and in human mode to a file.

    python -m benchmarks.render_fps

The frames are drawn from the infos of one episode (10 s, paper-9 wind, the paper's controller),
recorded first, so that only drawing is timed. The env runs ``STEPS`` steps of a held action
(``env.render()`` after each step with rgb_array, as ``RecordVideo`` does; human mode draws by
itself at every step, here into a temporary ``.rrd`` through ``TMAV_RERUN_SAVE``). Each figure is
the best of ``RUNS`` runs: the machine is shared, and other load only adds time.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import tmav_gym  # noqa: F401  (registers the ids)
from tmav_gym.render import RERUN_SAVE, make_renderer

SIZE = 480  # px, width and height of a frame
STEPS = 250  # env steps per timed run
RUNS = 5
ACTION = np.array([0.1, -0.1, 0.0])  # held direct action, near hover


def best_rate(run, count: int) -> float:
    """``count`` / (the shortest of ``RUNS`` timings of ``run()``), per second."""
    best = float("inf")
    for _ in range(RUNS):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return count / best


def frames_per_second() -> float:
    env = gym.make("TetheredHover-v0", wind="paper-9")
    _, info = env.reset(seed=0)
    infos = [info]
    done = False
    while not done:
        *_, terminated, truncated, info = env.step(env.unwrapped.baseline_action())
        infos.append(info)
        done = terminated or truncated
    renderer = make_renderer("rgb_array", env.unwrapped.settings, SIZE, SIZE)
    renderer(infos[0])  # the first frame draws the background

    def draw() -> None:
        for info in infos:
            renderer(info)

    fps = best_rate(draw, len(infos))
    renderer.close()
    return fps


def steps_per_second(render_mode: str | None) -> float:
    env = gym.make("TetheredHover-v0", render_mode=render_mode, wind="paper-9", episode_seconds=STEPS * 0.02)
    frame_each_step = render_mode == "rgb_array"

    def episode() -> None:
        env.reset(seed=0)
        for _ in range(STEPS):
            env.step(ACTION)
            if frame_each_step:
                env.render()

    episode()  # warm: kernels, renderer
    rate = best_rate(episode, STEPS)
    env.close()
    return rate


def main() -> None:
    print(f"rgb_array frames at {SIZE} x {SIZE}: {frames_per_second():.0f} frames/s")
    print("TetheredHover-v0 steps/s:")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[RERUN_SAVE] = str(Path(tmp) / "live.rrd")
        for mode, what in ((None, "render_mode=None"), ("rgb_array", "render_mode='rgb_array', render() each step"),
                           ("human", "render_mode='human', to a .rrd file")):
            print(f"  {what + ':':45s} {steps_per_second(mode):6.0f}")


if __name__ == "__main__":
    main()
