"""Start states: the tether in a static equilibrium (ground contact included) for any start."""

import math

import numpy as np
import pytest

from tmav_gym.config import SimConfig
from tmav_gym.physics.statics import RESIDUAL_TOL, static_residual
from tmav_gym.sim import initial_state
from tmav_gym.physics.params import P_EA, P_GRAVITY, P_LINEAR_DENSITY, P_TETHER_LENGTH, S_NODES


@pytest.mark.parametrize("n_nodes", [5, 9, 20])
def test_start_shapes_are_static_equilibria(n_nodes):
    p = SimConfig().replace(tether={"n_nodes": n_nodes}).params_array()
    L = p[P_TETHER_LENGTH]
    w = p[P_LINEAR_DENSITY] * L / (n_nodes - 1) * p[P_GRAVITY]
    rng = np.random.default_rng(n_nodes)
    worst = 0.0
    for _ in range(300):
        D, Z, a = rng.uniform(0, 3), rng.uniform(5, 10), rng.uniform(0, 2 * math.pi)
        if D * D + Z * Z > L * L:
            continue
        top = np.array([D * math.cos(a), D * math.sin(a), Z])
        y = initial_state(top, np.zeros(3), params=p, n_nodes=n_nodes)
        nodes = y[S_NODES:S_NODES + 3 * (n_nodes - 2)].reshape(-1, 3)
        assert np.all(nodes[:, 2] >= 0.0)
        seg = np.linalg.norm(np.diff(np.vstack([np.zeros(3), nodes, top]), axis=0), axis=1)
        assert np.median(seg) > 0.5 * L / (n_nodes - 1)  # spread along the tether, not collapsed
        assert np.all(seg <= L / (n_nodes - 1) * (1 + 1e-3))  # no element stretched beyond its weight's pull
        worst = max(worst, static_residual(nodes, top, L, w, p[P_EA]))
    assert worst < RESIDUAL_TOL
