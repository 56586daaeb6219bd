"""On how many numba threads a batch's step runs: one, or all of them, whichever has lately been
faster for that batch.

A parallel region ends when every thread of its team has arrived, even threads with no block to
run, and numba's OpenMP threads spin while they wait. On a machine whose cores are taken, a
spinning thread uses up its time slice and is preempted, and the step then waits for its next
one: 1-20 ms per step at any batch size (a 1-env step computes in 0.05 ms). On a quiet machine
the threads share a large batch's blocks (about twice the speed on two cores). Neither the batch
size nor the thread count says which case holds, so the step is timed in both modes, the faster
kept and the other tried again now and then. ``OMP_WAIT_POLICY=PASSIVE`` also avoids the waits
but acts on the whole process and only if set before the OpenMP library loads: not set here.
Results do not depend on the choice: the blocks of lanes are independent (``sim.n_blocks``).
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numba

from .. import sim

__all__ = ["ThreadChoice"]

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

    def run(self, kernel: Callable[..., Any], *args: Any, learn: bool = True) -> Any:
        """The call in the mode that has been faster; ``learn``: timed, and now and then in the other."""
        threads = numba.get_num_threads()
        if threads == 1 or sim.n_blocks(self.num_envs, threads) == 1:
            return _serial(kernel, args, threads)  # nothing for a second thread to do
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
        out = _serial(kernel, args, threads) if mode == 0 else kernel(*args, threads)
        if learn:
            dt = self.clock() - t0
            m = self.mean[mode]
            self.mean[mode] = dt if m is None else m + WEIGHT * (dt - m)
            self.kept_s = self.kept_s + dt if mode == kept else 0.0
        return out


def _serial(kernel, args, threads):
    numba.set_num_threads(1)  # a team of one: no other thread is woken or waited for
    try:
        return kernel(*args, 1)
    finally:
        numba.set_num_threads(threads)
