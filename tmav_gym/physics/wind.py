"""Wind at time t: a mean, one sinusoid along a horizontal direction (the paper's disturbance), and
optional gusts sampled beforehand (e.g. Dryden turbulence, ``dryden.py``), uniform in space.

``wind`` is the vector laid out in ``params`` (W_*); ``gusts`` is an (m, 3) series in m/s with
spacing ``wind[W_GUST_DT]`` seconds, linearly interpolated and held after its end.
"""

import math

import numpy as np
from numba import njit

from .params import (
    FASTMATH,
    W_AMPLITUDE,
    W_DIR_X,
    W_DIR_Y,
    W_FREQUENCY,
    W_GUST_DT,
    W_MEAN_X,
    W_MEAN_Y,
    W_MEAN_Z,
    W_PHASE,
)


@njit(cache=True, fastmath=FASTMATH)
def wind_velocity(t, wind, gusts):
    """Air velocity (m/s, world) at time t (s): mean + A sin(2 pi f t + phase) along (dir_x, dir_y) + gusts."""
    s = wind[W_AMPLITUDE] * math.sin(2.0 * math.pi * wind[W_FREQUENCY] * t + wind[W_PHASE])
    out = np.empty(3)
    out[0] = wind[W_MEAN_X] + s * wind[W_DIR_X]
    out[1] = wind[W_MEAN_Y] + s * wind[W_DIR_Y]
    out[2] = wind[W_MEAN_Z]
    dt = wind[W_GUST_DT]
    m = gusts.shape[0]
    if dt > 0.0 and m > 0:
        x = t / dt
        i = int(math.floor(x))
        if i < 0:
            i, frac = 0, 0.0
        elif i >= m - 1:
            i, frac = m - 1, 0.0
        else:
            frac = x - i
        j = min(i + 1, m - 1)
        for k in range(3):
            out[k] += (1.0 - frac) * gusts[i, k] + frac * gusts[j, k]
    return out
