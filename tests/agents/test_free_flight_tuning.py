"""agents.headroom's ``mean_rms`` and PD law (``python -m benchmarks.free_flight_tuning``): its
episodes are tmav evaluate's, and the PD law keeps to the paper's tilt limit."""

import math

import numpy as np

from agents.evaluate import run_episodes
from agents.policy import load_policy
from agents.train_ppo import TEST_SEED
from agents.headroom import mean_rms, pd_law
from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv


def test_the_zero_residual_scores_what_tmav_evaluate_scores_for_the_paper():
    n = 4
    env = TetheredHoverVectorEnv(num_envs=n, action_mode="residual", tethered=False, wind="random")
    rms, _ = run_episodes(load_policy("paper"), "free", "random", TEST_SEED, n)
    assert mean_rms(env, TEST_SEED) == float(rms.mean())


def test_the_pd_law_keeps_the_tilt_limit_and_holds_a_hover():
    cfg = SimConfig()
    law = pd_law(9.0, 5.0, cfg)
    obs = np.zeros((3, 24))
    obs[0, 0:3] = (5.0, -5.0, 0.0)  # far off: the horizontal command saturates
    obs[1, 3:6] = (0.0, 0.0, -3.0)  # sinking: more thrust
    t = law(obs)
    g, m = cfg.vehicle.gravity, cfg.vehicle.mass
    assert np.allclose(t[2], (0.0, 0.0, m * g))  # at the target, at rest: hover thrust
    a_xy = np.linalg.norm(t[0, :2]) / m
    assert math.isclose(a_xy, 0.98 * g * math.tan(math.radians(cfg.controller.phi_max_deg)))
    assert t[1, 2] > m * g
