"""The disturbance observer (``tmav_gym.control.disturbance``): Newton's law on the observed velocity."""

import numpy as np
import pytest

from tmav_gym.config import SimConfig
from tmav_gym.control.disturbance import DisturbanceObserver
from tmav_gym.physics.params import C_GRAVITY, C_MASS


def test_it_recovers_a_constant_force_on_a_point_mass():
    """A point mass under a held thrust along a tilted body axis, a tether force and an unknown
    constant force: the estimate is that force (exact for held forces), zero before two readings
    and again after a reset."""
    c = SimConfig().controller_array()
    m, g, dt = c[C_MASS], c[C_GRAVITY], 0.02
    obs = DisturbanceObserver(c, dt, 2, tau=0.0)
    unknown = np.array([[1.5, -0.7, 0.3], [-2.0, 0.1, -0.4]])
    tether = np.array([[0.2, 0.0, -2.5], [0.0, 0.3, -2.0]])
    tilt = 0.1
    R = np.repeat(np.array([[[np.cos(tilt), 0.0, np.sin(tilt)], [0.0, 1.0, 0.0],
                             [-np.sin(tilt), 0.0, np.cos(tilt)]]]), 2, axis=0)
    f = np.array([22.0, 24.0])
    v = np.zeros((2, 3))
    est = obs.update(v, R, tether)
    assert np.array_equal(est, np.zeros((2, 3)))
    for _ in range(3):
        obs.applied(f[:, None] * R[:, :, 2] * np.array([1.0, 1.0, 1.0]))
        accel = (f[:, None] * R[:, :, 2] + tether + unknown - np.array([0.0, 0.0, m * g])) / m
        v = v + dt * accel
        est = obs.update(v, R, tether)
        assert est == pytest.approx(unknown, abs=1e-9)
    obs.reset(np.array([True, False]))
    assert np.array_equal(obs.estimate[0], np.zeros(3)) and np.any(obs.estimate[1])
    est = obs.update(v, R, tether)  # env 0's first reading after the reset: no estimate yet
    assert np.array_equal(est[0], np.zeros(3))


def test_the_low_pass_follows_a_step_with_its_time_constant():
    c = SimConfig().controller_array()
    m, g, dt, tau = c[C_MASS], c[C_GRAVITY], 0.02, 0.05
    obs = DisturbanceObserver(c, dt, 1, tau=tau)
    R = np.eye(3)[None]
    v = np.zeros((1, 3))
    obs.update(v, R, np.zeros((1, 3)))
    hover = np.array([m * g])
    for k in range(1, 6):
        obs.applied(hover[:, None] * np.array([[0.0, 0.0, 1.0]]))
        v = v + dt * np.array([[1.0, 0.0, 0.0]]) / m  # 1 N along x, unknown to it
        est = obs.update(v, R, np.zeros((1, 3)))
        assert est[0, 0] == pytest.approx(1.0 - np.exp(-k * dt / tau), rel=1e-9)


def test_the_estimate_is_limited():
    c = SimConfig().controller_array()
    m, g, dt = c[C_MASS], c[C_GRAVITY], 0.02
    obs = DisturbanceObserver(c, dt, 1, tau=0.0, limit=3.0)
    R = np.eye(3)[None]
    v = np.zeros((1, 3))
    obs.update(v, R, np.zeros((1, 3)))
    obs.applied(np.array([[0.0, 0.0, m * g]]))
    est = obs.update(v + dt * np.array([[4.0, 0.0, 3.0]]) / m, R, np.zeros((1, 3)))  # 5 N unknown
    assert est[0] == pytest.approx([2.4, 0.0, 1.8], rel=1e-9)
