"""Property-based: over env keywords, reset options and actions, the env either refuses the input
with a documented exception (``TypeError`` for an unknown keyword, ``ValueError`` / ``ConfigError``
for a bad value, naming it) or runs, and then every observation is finite and inside the
observation space, every reward finite."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tmav_gym.envs import TetheredHoverEnv

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
anything_numeric = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                             st.booleans(), st.none(), st.text(max_size=3))


def maybe(strategy, bad=anything_numeric):
    """Mostly good values, one in 16 garbage (which must be refused cleanly)."""
    return st.integers(0, 15).flatmap(lambda k: bad if k == 0 else strategy)


keywords = st.fixed_dictionaries({}, optional={
    "tethered": maybe(st.booleans()),
    "n_nodes": maybe(st.integers(2, 40), st.integers(-3, 400)),
    "attitude": maybe(st.sampled_from(["geometric", "ideal"])),
    "action_mode": maybe(st.sampled_from(["direct", "residual"])),
    "residual_scale": maybe(st.floats(0.0, 20.0)),
    "target": maybe(st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(1.0, 10.0)), st.tuples(finite, finite, finite)),
    "target_range": maybe(st.one_of(st.none(), st.fixed_dictionaries({
        "height": st.one_of(st.floats(0.0, 12.0), st.tuples(st.floats(0.0, 9.0), st.floats(6.0, 12.0))),
        "radius": st.floats(-1.0, 6.0)}))),
    "wind": maybe(st.one_of(st.sampled_from(["random", "none", "paper-3", "paper-9"]), st.floats(0.0, 15.0),
                            st.fixed_dictionaries({"type": st.just("random"),
                                                   "amplitude": st.tuples(st.floats(0, 3), st.floats(3, 8)),
                                                   "mean_speed": st.tuples(st.floats(0, 2), st.floats(2, 5))}))),
    "turbulence": maybe(st.one_of(st.none(), st.sampled_from(["light", "moderate", "severe"]), st.floats(0.0, 30.0),
                                  st.fixed_dictionaries({"dt": st.floats(1e-8, 0.1)}))),
    "ctrl_dt": maybe(st.sampled_from([0.002, 0.01, 0.02, 0.04]), st.floats(1e-4, 0.1)),
    "episode_seconds": maybe(st.sampled_from([0.04, 0.2, 1.0, 10.0])),
    "start": maybe(st.sampled_from(["near_target", "takeoff"])),
    "start_position_noise": maybe(st.floats(0.0, 3.0)),
    "start_velocity_noise": maybe(st.floats(0.0, 3.0)),
    "attitude_obs": maybe(st.sampled_from(["matrix", "quaternion"])),
    "observe_wind": maybe(st.booleans()),
    "sensor_noise": maybe(st.one_of(st.none(), st.booleans(), st.floats(0.0, 3.0))),
    "floor_height": maybe(st.floats(-1.0, 0.8)),
    "max_distance": maybe(st.floats(0.5, 40.0)),
    "action_rate_weight": maybe(st.floats(0.0, 1.0)),
    "tilt_weight": maybe(st.floats(0.0, 1.0)),
    "error_reward": maybe(st.sampled_from(["rms", "squared"])),
    "termination_penalty": maybe(st.one_of(st.just("auto"), st.floats(0.0, 1e3))),
    "config": st.one_of(st.none(), st.fixed_dictionaries({"tether": st.fixed_dictionaries(
        {}, optional={"young_modulus": st.floats(1e6, 2e12), "length": st.floats(1.0, 30.0),
                      "damping": st.floats(0.0, 2000.0)})})),
})
options = st.one_of(st.none(), st.fixed_dictionaries({}, optional={
    "wind": st.sampled_from(["none", "random", "paper-5"]),
    "turbulence": st.sampled_from([None, "light"]),
    "start": st.sampled_from(["near_target", "takeoff"]),
}))
actions = st.lists(st.one_of(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
    st.tuples(st.floats(allow_nan=False), st.floats(allow_nan=False), st.floats(allow_nan=False)),  # clipped
    st.just((math.nan, 0.0, 0.0)),
), min_size=1, max_size=4)


@pytest.mark.usefixtures("warm")
@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow is garbage in, not a finite answer
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(kw=keywords, opts=options, acts=actions, seed=st.integers(0, 2**31 - 1))
def test_any_input_is_refused_cleanly_or_runs_finite(kw, opts, acts, seed):
    try:
        env = TetheredHoverEnv(**kw)
    except (TypeError, ValueError) as exc:  # ConfigError is a ValueError
        assert str(exc), "an error must say what is wrong"
        event("refused at make")
        return
    event("ran")
    obs, info = env.reset(seed=seed, options=opts)
    space = env.observation_space
    assert np.all(np.isfinite(obs)) and space.contains(obs)
    assert np.array_equal(info["target"], env.target) and info["target"][2] > env.settings.kwargs["floor_height"]
    for a in acts:
        a = np.array(a)
        if np.isnan(a).any():
            with pytest.raises(ValueError, match="NaN"):
                env.step(a)
            continue
        obs, reward, terminated, truncated, info = env.step(a)
        assert np.all(np.isfinite(obs)) and space.contains(obs), obs
        assert math.isfinite(reward)
        assert math.isfinite(info["episode_rms_error"])
        if terminated or truncated:
            obs, info = env.reset()
            assert np.all(np.isfinite(obs)) and space.contains(obs)
