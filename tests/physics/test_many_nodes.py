"""The node limit of the fixed 2 ms step (``sim.MAX_NODES_FIXED``): stable at it over the paper's
conditions, blown up well above it, where the accurate integrator (64 sub-steps) holds.

Why there is a limit (see the constant's comment): the step is stiff only along each element's axis
at the step's start, and short elements turning or snapping taut within a step put their stiff
axial force off that axis, where it is explicit; the error grows with h (n - 1) / L. The same
kernels at h / 64 (the accurate integrator) hold at 257 nodes, so it is not an indexing problem.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from test_robustness import run_batch

import tmav_gym  # noqa: F401  (registers the env ids)
from tmav_gym import sim
from tmav_gym.config import SimConfig
from tmav_gym.envs import BaselinePolicy
from tmav_gym.physics import params as P
from tmav_gym.scenarios import NO_GUSTS, TARGET, kernel_settings, sinusoidal_wind

LIMIT = sim.MAX_NODES_FIXED


def _run(n: int, integrator: str, start, amplitude: float, duration: float, phase: float = 0.0):
    """The paper's closed loop (eqs 18-25 every 2 ms) in its 0.5 Hz X wind; states every 10 steps."""
    cfg = SimConfig().replace(tether={"n_nodes": n}, sim={"integrator": integrator})
    p, c = cfg.params_array(), cfg.controller_array()
    h, code, sub = kernel_settings(cfg)
    s0 = sim.initial_state(np.asarray(start, dtype=float), params=p, n_nodes=n)
    states, _ = sim.run_baseline(s0, np.asarray(TARGET, dtype=float), 0.0, h, int(round(duration / h)), 1, p, c,
                                 sinusoidal_wind(amplitude, phase=phase), NO_GUSTS, n, code, sub, 10)
    return states


def _intact(states: np.ndarray, n: int, L: float = 10.0) -> bool:
    """Finite, and no node nor the vehicle beyond the tether's reach (a blown-up chain is far past it)."""
    if not np.all(np.isfinite(states)):
        return False
    nodes = states[:, P.S_NODES:P.S_NODES + 3 * (n - 2)].reshape(len(states), n - 2, 3)
    reach = max(np.linalg.norm(nodes, axis=2).max(initial=0.0), np.linalg.norm(states[:, :3], axis=1).max())
    return bool(reach < 1.01 * L)


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), TARGET], ids=["takeoff", "hover"])
@pytest.mark.parametrize("amplitude", [0.0, 3.0, 5.0, 7.0, 9.0, 10.0])
def test_fixed_step_holds_at_the_limit_in_the_paper_runs(start, amplitude):
    assert _intact(_run(LIMIT, "fixed", start, amplitude, 10.0), LIMIT)


def test_fixed_step_holds_at_the_limit_under_random_commands():
    # test_robustness's runs (wind to 15 m/s, random commands, ground and airborne starts) at the limit
    states, kind, bad_step, max_speed, _, _ = run_batch(SimConfig().replace(tether={"n_nodes": LIMIT}), 7, 200)
    assert np.all(bad_step < 0) and np.all(np.isfinite(states))
    assert max_speed.max() < 100.0


def test_batched_env_holds_at_the_limit_from_a_takeoff():
    env = gymnasium.make_vec("TetheredHover-v0", num_envs=4, vectorization_mode="vector_entry_point",
                             n_nodes=LIMIT, start="takeoff")
    obs, _ = env.reset(seed=0)
    policy = BaselinePolicy(env)
    for _ in range(env.unwrapped.max_steps):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert not info["nonfinite"].any()
        assert np.linalg.norm(info["tether_nodes"], axis=-1).max() < 10.1
        if (terminated | truncated).any():
            break
    env.close()


@pytest.mark.parametrize("n", [129, 257])
def test_well_above_the_limit_the_fixed_step_blows_up_and_the_accurate_one_holds(n):
    # an expected fact, not a wish: the take-off in the paper's 9 m/s wind (the fixed step went
    # non-finite after 0.08 s at 257 nodes and 1.1 s at 129)
    assert not _intact(_run(n, "fixed", (0.0, 0.0, 0.0), 9.0, 1.5), n)
    assert _intact(_run(n, "accurate", (0.0, 0.0, 0.0), 9.0, 1.5), n)
