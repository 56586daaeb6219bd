"""The set-point ramp (``tmav_gym.control.ramp``): moves at its speed along the line, arrives exactly."""

import numpy as np
import pytest

from tmav_gym.control.ramp import SetpointRamp


def test_the_reference_moves_at_the_speed_to_the_target_and_stays_there():
    ramp = SetpointRamp(2, dt=0.02, speed=1.0)
    start = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    target = np.array([[0.0, 0.0, 10.0], [1.0, 2.0, 3.0]])  # env 1 starts at its target
    ramp.reset(None, start, target)
    positions, velocities = zip(*(ramp.reference() for _ in range(600)))
    z = np.array([p[0, 2] for p in positions])
    np.testing.assert_allclose(z[:500], 0.02 * np.arange(500), atol=1e-12)  # 1 m/s from the start
    assert np.all(z[500:] == 10.0)  # arrived: the target exactly
    vz = np.array([v[0, 2] for v in velocities])
    assert np.all(vz[:500] == 1.0) and np.all(vz[500:] == 0.0)
    assert all(np.array_equal(p[1], target[1]) for p in positions)  # never ramps
    assert all(not v[1].any() for v in velocities)


def test_reset_restarts_only_the_masked_envs():
    ramp = SetpointRamp(2, dt=0.1, speed=2.0)
    ramp.reset(None, np.zeros((2, 3)), np.array([[10.0, 0, 0], [0, 10.0, 0]]))
    for _ in range(3):
        ramp.reference()
    elsewhere = np.array([[0.0, 0, 5.0], [9.0, 9.0, 9.0]])
    ramp.reset(np.array([True, False]), elsewhere, elsewhere + [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    pos, vel = ramp.reference()
    np.testing.assert_allclose(pos[0], [0.0, 0.0, 5.0])
    np.testing.assert_allclose(vel[0], [0.0, 0.0, 2.0])
    np.testing.assert_allclose(pos[1], [0.0, 0.6, 0.0])  # env 1 carries on: 3 steps of 0.2 m


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan")])
def test_a_speed_must_be_positive(speed):
    with pytest.raises(ValueError, match="speed"):
        SetpointRamp(1, dt=0.02, speed=speed)
