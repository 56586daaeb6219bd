"""How a batch's step runs on several cores: its blocks of lanes on a pool of threads
(``run_blocks``), on one thread or on ``numba.get_num_threads()`` of them, whichever has lately
been faster for that batch (``ThreadChoice``).

Why threads of our own, not a numba ``prange``: a compiled block releases the GIL, so plain threads
share the blocks with nothing compiled for them, whereas a ``parallel=True`` kernel is compiled (and
LLVM re-optimises all the code it calls) once more on a new user's first run, about a quarter of
that first run. Why the choice: handing a block to another thread costs tens of microseconds, and
on a machine whose cores are taken the other thread may wait for its time slice; on a quiet
machine the threads share a large batch's blocks (about twice the speed on two cores). Neither
the batch size nor the thread count says which case holds, so the step is timed in both modes, the
faster kept and the other tried again now and then. Results do not depend on the choice or the
split: the blocks of lanes are independent (``sim.n_blocks``).
"""

from __future__ import annotations

import itertools
import os
import time
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any, Callable, Iterator

import numba

from .. import sim

__all__ = ["ThreadChoice", "run_blocks"]

WEIGHT = 0.25  # of a new timing in a mode's running mean: a few steps follow a change of load
# the other mode is tried once the kept one has run 1 / TRY_SHARE times the other's mean, so that
# trying a slow mode costs at most about this share of the time
TRY_SHARE = 0.05


class ThreadChoice:
    """Runs ``kernel(*args, n_threads)`` serially (``numba.set_num_threads(1)``) or on all numba
    threads, for one batch size; ``clock`` is for tests."""

    def __init__(self, num_envs: int, clock: Callable[[], float] = time.perf_counter):
        self.num_envs = num_envs
        self.clock = clock
        self.threads = 0  # numba.get_num_threads() the means below belong to
        self.mean: list[float | None] = [None, None]  # s per call: serial, parallel
        self.kept_s = 0.0  # s in the kept mode since the other was last tried

    def run(self, kernel: Callable[..., Any], *args: Any, learn: bool = True, **kwargs: Any) -> Any:
        """The call in the mode that has been faster; ``learn``: timed, and now and then in the other.
        ``kwargs`` go to the kernel after the thread count."""
        threads = numba.get_num_threads()
        if threads == 1 or sim.n_blocks(self.num_envs, threads) == 1:
            return _serial(kernel, args, threads, kwargs)  # nothing for a second thread to do
        if threads != self.threads:
            self.threads, self.mean, self.kept_s = threads, [None, None], 0.0
        serial_s, parallel_s = self.mean
        if serial_s is None or parallel_s is None:
            kept = mode = 0 if serial_s is None else 1
        else:
            kept = mode = 0 if serial_s <= parallel_s else 1
            if learn and self.kept_s * TRY_SHARE >= self.mean[1 - kept]:
                mode = 1 - kept
        t0 = self.clock()
        out = _serial(kernel, args, threads, kwargs) if mode == 0 else kernel(*args, threads, **kwargs)
        if learn:
            dt = self.clock() - t0
            m = self.mean[mode]
            self.mean[mode] = dt if m is None else m + WEIGHT * (dt - m)
            self.kept_s = self.kept_s + dt if mode == kept else 0.0
        return out


def _serial(kernel, args, threads, kwargs):
    numba.set_num_threads(1)  # a team of one: no other thread is woken or waited for
    try:
        return kernel(*args, 1, **kwargs)
    finally:
        numba.set_num_threads(threads)


_pool: ThreadPoolExecutor | None = None


def _threads_pool() -> ThreadPoolExecutor:
    global _pool
    if _pool is None:  # created on first use: a process that never batches starts no thread
        _pool = ThreadPoolExecutor(max_workers=max((os.cpu_count() or 1) - 1, 1), thread_name_prefix="tmav-block")
    return _pool


def run_blocks(block: Callable[..., Any], n_env: int, n_threads: int, *args: Any,
               between: Iterator[Callable[[], None]] | None = None) -> None:
    """``block(lo, hi, *args)`` for the blocks of a batch of ``n_env`` (``sim.n_blocks``), on the calling
    thread and up to ``min(n_threads, numba.get_num_threads()) - 1`` pool threads, each taking the next
    block not yet taken. ``block`` writes disjoint rows of its outputs. An exception in a block is
    raised here once no thread is still running one (so none writes while the caller recovers).

    ``between``: Python work (jobs that must not raise and touch none of the blocks' arrays); the
    calling thread runs the next job after each block it takes, while the pool threads run blocks.
    Why: a job holds the GIL, so the pool threads can only start a block while it does not; one job
    at a time between the caller's own compiled blocks keeps that wait short. The jobs left when
    the blocks are done stay in the iterator for the caller."""
    nb = sim.n_blocks(n_env, n_threads)
    taken = itertools.count()  # next() on it is atomic under the GIL

    def take_blocks(jobs: Iterator[Callable[[], None]] | None) -> None:
        for bi in taken:
            if bi >= nb:
                return
            block(bi * n_env // nb, (bi + 1) * n_env // nb, *args)
            job = None if jobs is None else next(jobs, None)
            if job is not None:
                job()

    team = min(n_threads, numba.get_num_threads(), nb)
    if team <= 1:
        take_blocks(between)
        return
    pool = _threads_pool()
    helpers = [pool.submit(take_blocks, None) for _ in range(team - 1)]
    try:
        take_blocks(between)
    finally:
        wait(helpers)
    for f in helpers:
        f.result()  # re-raises a block's exception
