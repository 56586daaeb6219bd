"""agents.headroom's predictive law (``python -m benchmarks.free_flight_mpc``): the state it reads
off the observation is the vehicle's, and it beats the paper's law where the attitude is ideal."""

import numpy as np

from agents.train_ppo import TEST_SEED
from agents.headroom import acceleration_and_jerk, mean_rms, mpc_law
from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv

CTRL_DT = 0.02  # s


def test_the_acceleration_and_its_rate_read_off_the_observation_are_the_vehicles():
    cfg = SimConfig()
    m, g = cfg.vehicle.mass, cfg.vehicle.gravity
    env = TetheredHoverVectorEnv(num_envs=1, action_mode="direct", tethered=False, wind="none")
    obs, _ = env.reset(seed=3)
    steps = 60
    command = np.empty((steps, 3))
    seen = np.empty((steps + 1, 24))
    seen[0] = obs[0]
    for k in range(steps):  # a slow sweep of the thrust direction, well inside every limit
        t = k * CTRL_DT
        command[k] = m * np.array([2.0 * np.sin(3.0 * t), 1.5 * np.cos(2.0 * t) - 1.5, g])
        obs, *_ = env.step(env.thrust_to_action(command[k][None]))
        seen[k + 1] = obs[0]
    seen = seen.astype(np.float64)
    thrust = np.r_[np.linalg.norm(command, axis=1), np.linalg.norm(command[-1])]
    acc, jerk = acceleration_and_jerk(seen, thrust, m)
    # the velocity's central difference against the acceleration (gravity and the small frame drag
    # aside), and the acceleration's against its rate, away from the first steps
    dv = (seen[2:, 3:6] - seen[:-2, 3:6]) / (2 * CTRL_DT)
    horizontal = slice(10, steps - 1)
    assert np.abs(dv[horizontal, :2] - acc[1:-1][horizontal, :2]).max() < 0.02 * np.abs(acc[:, :2]).max()
    da = (acc[2:] - acc[:-2]) / (2 * CTRL_DT)
    assert np.abs(da[horizontal, :2] - jerk[1:-1][horizontal, :2]).max() < 0.08 * np.abs(jerk[:, :2]).max()


def test_with_the_ideal_attitude_the_predictive_law_recovers_faster_than_the_papers():
    n = 3
    common = {"num_envs": n, "tethered": False, "wind": "random", "attitude": "ideal"}
    paper = mean_rms(TetheredHoverVectorEnv(action_mode="residual", **common), TEST_SEED)
    mpc = mean_rms(TetheredHoverVectorEnv(action_mode="direct", **common), TEST_SEED, mpc_law(SimConfig(), n, None, 0.0))
    assert mpc < 0.9 * paper
