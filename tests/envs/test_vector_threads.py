"""The batched step's thread choice (``envs._threads``): the same bits on any thread count and
block split, and the choice follows the faster mode (timed with a fake clock, no real timings)."""

import numba
import numpy as np
import pytest

from tmav_gym import sim
from tmav_gym.envs import _kernels as K
from tmav_gym.envs import _threads
from tmav_gym.envs.vector import TetheredHoverVectorEnv

THREADS = numba.config.NUMBA_NUM_THREADS
several_threads = pytest.mark.skipif(THREADS < 2, reason="one numba thread: every step is serial")


def _step_args(num_envs):
    """``step_batch``'s arguments (without the thread count) after a few random steps."""
    venv = TetheredHoverVectorEnv(num_envs=num_envs, wind="random", turbulence="light", sensor_noise=True)
    venv.reset(seed=7)
    rng = np.random.default_rng(0)
    for _ in range(5):
        venv.step(rng.uniform(-1.0, 1.0, (num_envs, 3)))
    b, s = venv._batch, venv.settings
    steps1 = b.steps + 1
    return (rng.uniform(-1.0, 1.0, (num_envs, 3)), b.states, b.steps * s.ctrl_dt, steps1 * s.ctrl_dt, s.h,
            s.n_substeps, s.p, s.c, b.winds, b.gusts, s.n, s.integrator, s.accurate_substeps, b.targets, s.e,
            b.prev_actions, b.noise, np.minimum(steps1, b._n_rows - 1), s.noise_std, s.obs_high, b.armed,
            np.maximum(s.n_steps - steps1, 0))


@pytest.mark.parametrize("num_envs", [1, 5, 40, 2 * sim.BLOCK_LANES + 3])
def test_same_bits_on_any_thread_count_and_split(warm, num_envs):
    args = _step_args(num_envs)
    ref = K.step_batch(*args, 1)
    before = numba.get_num_threads()
    try:
        for team in range(1, THREADS + 1):
            numba.set_num_threads(team)
            for n_threads in (1, 2, 3, 8):
                for r, o in zip(ref, K.step_batch(*args, n_threads)):
                    assert np.array_equal(r, o, equal_nan=True), (team, n_threads)
    finally:
        numba.set_num_threads(before)
    for learn in (True, False):  # whichever mode it picks
        choice = _threads.ThreadChoice(num_envs)
        for _ in range(3):
            for r, o in zip(ref, choice.run(K.step_batch, *args, learn=learn)):
                assert np.array_equal(r, o, equal_nan=True)


class _Fake:
    """A kernel whose call advances a fake clock by the cost of the team it runs on."""

    def __init__(self, serial_s, parallel_s):
        self.t = 0.0
        self.cost = [serial_s, parallel_s]
        self.teams = []

    def clock(self):
        return self.t

    def __call__(self, x, n_threads):
        team = numba.get_num_threads()
        self.teams.append(team)
        self.t += self.cost[team > 1]
        return x


@several_threads
@pytest.mark.parametrize("faster", [0, 1])
def test_keeps_the_faster_mode_and_tries_the_other_rarely(faster):
    fake = _Fake(*((1e-3, 5e-3) if faster == 0 else (5e-3, 1e-3)))
    choice = _threads.ThreadChoice(256, clock=fake.clock)
    for _ in range(2000):
        assert choice.run(fake, 3) == 3
    on_fast = (np.array(fake.teams[2:]) > 1) == bool(faster)  # after one call in each mode
    assert on_fast.mean() > 0.98
    assert (~on_fast).sum() * 5e-3 <= 1.5 * _threads.TRY_SHARE * fake.t  # time spent trying the slow one
    assert numba.get_num_threads() == THREADS


@several_threads
def test_follows_a_change_of_load():
    fake = _Fake(1e-3, 5e-3)
    choice = _threads.ThreadChoice(256, clock=fake.clock)
    for _ in range(500):
        choice.run(fake, 0)
    fake.cost = [5e-3, 1e-3]  # the machine became quiet: parallel pays
    for _ in range(2000):
        choice.run(fake, 0)
    assert np.mean(np.array(fake.teams[-500:]) > 1) > 0.98
    fake.cost = [1e-3, 5e-3]  # busy again
    for _ in range(100):
        choice.run(fake, 0)
    assert np.mean(np.array(fake.teams[-50:]) == 1) > 0.9


@several_threads
def test_serial_without_timing_when_a_second_thread_has_nothing_to_do():
    fake = _Fake(1e-3, 1e-9)
    choice = _threads.ThreadChoice(1, clock=fake.clock)
    for _ in range(50):
        choice.run(fake, 0)
    assert set(fake.teams) == {1} and choice.mean == [None, None]


@several_threads
def test_the_thread_count_is_restored_after_an_error():
    def failing(n_threads):
        assert numba.get_num_threads() == 1
        raise FloatingPointError

    fake = _Fake(1e-3, 5e-3)
    choice = _threads.ThreadChoice(256, clock=fake.clock)
    for _ in range(5):
        choice.run(fake, 0)
    mean = list(choice.mean)
    with pytest.raises(FloatingPointError):
        choice.run(failing)
    assert numba.get_num_threads() == THREADS and choice.mean == mean


@pytest.mark.parametrize("n_threads", [1, 2, 8])
def test_run_blocks_splits_like_n_blocks_and_raises_a_block_s_error_once_no_block_runs(n_threads):
    ran = []

    def block(lo, hi, out, fail_at):
        ran.append((lo, hi))
        out[lo:hi] += 1
        if lo == fail_at:
            raise ZeroDivisionError(f"block at {lo}")

    n_env = 5 * sim.BLOCK_LANES + 3
    nb = sim.n_blocks(n_env, n_threads)
    blocks = [(b * n_env // nb, (b + 1) * n_env // nb) for b in range(nb)]
    out = np.zeros(n_env)
    _threads.run_blocks(block, n_env, n_threads, out, -1)
    assert sorted(ran) == blocks and np.all(out == 1)  # every env in exactly one block
    ran.clear()
    out[:] = 0
    with pytest.raises(ZeroDivisionError, match="block at 0"):
        _threads.run_blocks(block, n_env, n_threads, out, 0)
    # whatever ran, ran once and to its end before the error came back (no thread still writing)
    assert len(set(ran)) == len(ran) and set(ran) <= set(blocks)
    for lo, hi in blocks:
        assert np.all(out[lo:hi] == (1 if (lo, hi) in ran else 0))


@pytest.mark.parametrize("n_threads", [1, 2])
def test_run_blocks_runs_one_job_after_each_block_of_the_calling_thread_and_leaves_the_rest(n_threads):
    import threading

    caller = threading.get_ident()
    mine = []  # what the calling thread did, in order
    blocks = []

    def block(lo, hi):
        blocks.append((lo, hi))
        if threading.get_ident() == caller:
            mine.append("block")

    def job(k):
        assert threading.get_ident() == caller  # Python work stays on the calling thread
        mine.append(k)

    n_env = 4 * sim.BLOCK_LANES
    jobs = iter([lambda k=k: job(k) for k in range(100)])
    _threads.run_blocks(block, n_env, n_threads, between=jobs)
    assert len(blocks) == sim.n_blocks(n_env, n_threads)
    own = mine.count("block")
    assert own >= 1 and mine == [x for k in range(own) for x in ("block", k)]  # one job after each, in order
    for j in jobs:  # the rest is left for the caller, in order
        j()
    assert mine[2 * own:] == list(range(own, 100))
