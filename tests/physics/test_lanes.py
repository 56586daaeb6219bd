"""The block-of-lanes step (``physics.lanes``, ``sim.advance_block``): a simulation gets the same bits
whatever block it sits in, alone (``sim.advance``, a block of one lane at the fixed width one) or in a
batch (the fixed full-block width and the general one)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_robustness import random_commands, random_runs

from tmav_gym import sim
from tmav_gym.config import SimConfig
from tmav_gym.physics import params as P
from tmav_gym.physics.tether import atan2_nonneg
from tmav_gym.scenarios import kernel_settings

N = 40  # more than a full block (sim.BLOCK_LANES), so that both the fixed-width and the general kernels run


def _batch(cfg: SimConfig, seed: int = 3):
    rng = np.random.default_rng(seed)
    states, winds, _ = random_runs(cfg, rng, N)
    cmds = random_commands(cfg, rng, N)
    times = rng.uniform(0.0, 5.0, N)
    return states, cmds, times, winds


@pytest.mark.parametrize("tethered, integrator, attitude", [
    (True, "fixed", "geometric"), (False, "fixed", "geometric"), (True, "accurate", "geometric"),
    (True, "fixed", "ideal")])
def test_a_simulation_alone_gets_the_bits_it_gets_in_a_batch(tethered, integrator, attitude):
    cfg = SimConfig().replace(tethered=tethered, sim={"integrator": integrator}, attitude={"mode": attitude})
    if integrator == "accurate":
        cfg = cfg.replace(sim={"substeps": 4})
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    h, code, sub = kernel_settings(cfg)
    states, cmds, times, winds = _batch(cfg)
    gusts = np.zeros((N, 0, 3))
    lanes = sim.advance_batch(states, cmds, times, h, 10, p, c, winds, gusts, n, code, sub, 2)
    for i in range(N):
        one = sim.advance(states[i], cmds[i], times[i], h, 10, p, c, winds[i], gusts[i], n, code, sub)
        assert np.array_equal(lanes[i], one), f"simulation {i}"
    assert np.all(np.isfinite(lanes))


def test_a_simulation_gets_the_same_bits_in_any_block():
    cfg = SimConfig()
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    h, code, sub = kernel_settings(cfg)
    states, cmds, times, winds = _batch(cfg, seed=5)
    gusts = np.random.default_rng(1).normal(0.0, 1.0, (N, 40, 3))
    winds[:, P.W_GUST_DT] = 0.05
    whole = np.empty_like(states)
    sim.advance_block(states, cmds, times, 0, N, h, 10, p, c, winds, gusts, n, code, sub, None, whole)
    for lo, hi in [(0, 1), (5, 6), (N - 1, N), (3, 10), (7, N), (0, sim.BLOCK_LANES), (N - sim.BLOCK_LANES, N)]:
        part = np.full_like(states, np.nan)
        sim.advance_block(states, cmds, times, lo, hi, h, 10, p, c, winds, gusts, n, code, sub, None, part)
        assert np.array_equal(part[lo:hi], whole[lo:hi]), (lo, hi)
    for threads in (1, 2, 3):
        assert np.array_equal(sim.advance_batch(states, cmds, times, h, 10, p, c, winds, gusts, n, code, sub, threads),
                              whole)


def test_blocks_cover_the_batch_and_use_the_threads():
    for n_env in (1, 3, 16, 33, 1024):
        for threads in (1, 2, 8):
            nb = sim.n_blocks(n_env, threads)
            sizes = [(b + 1) * n_env // nb - b * n_env // nb for b in range(nb)]
            assert sum(sizes) == n_env and min(sizes) >= 1 and max(sizes) <= sim.BLOCK_LANES
            if n_env >= 4 * threads:
                assert nb >= threads


def test_atan2_nonneg_is_libm_to_rounding():
    rng = np.random.default_rng(0)
    y = np.abs(rng.standard_normal(20000)) * 10.0 ** rng.uniform(-8, 3, 20000)
    x = np.abs(rng.standard_normal(20000)) * 10.0 ** rng.uniform(-8, 3, 20000)
    y[:20] = 0.0
    x[10:30] = 0.0
    got = np.array([atan2_nonneg(a, b) for a, b in zip(y, x)])
    assert np.abs(got - np.arctan2(y, x)).max() <= 4.5e-16
    assert atan2_nonneg(1.0, 0.0) == pytest.approx(math.pi / 2, abs=2e-16)
