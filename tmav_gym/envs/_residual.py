"""``residual_base="paper+I+FF"``: the residual added to paper+I+FF's command, computed outside the kernels.

The base is :class:`~tmav_gym.envs.baseline.ObservedIntegralFeedforward` on the observation the
env returned last (exactly what ``tmav evaluate``'s paper+I+FF baseline computes from it); the sum
``T_base + residual_scale * a`` goes to the kernels as the direct-mode action that commands it
(``direct_action``: the saturated sum, as residual mode's command is saturated). Then the
observation's "previous action" entries, the action-rate reward and ``info["action"]`` are made
the residual's again, so the env reads as residual mode does. With ``observe_integral`` the
base's integrator state is appended to the observation. Shared by the single and the batched env,
on (N, ...) arrays.
"""

from __future__ import annotations

import numpy as np

from . import _kernels as K
from ._settings import Settings


def direct_actions(s: Settings, base, last_obs: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(clipped residuals, the direct actions commanding base + scale * residual); advances the base."""
    a_res = np.clip(actions, -1.0, 1.0)
    cmd = base.thrust(last_obs) + s.e[K.E_RESIDUAL_SCALE] * a_res[:, :3]
    direct = np.array([K.direct_action(t, s.c) for t in cmd])
    if s.winch:  # the drum entry keeps its own (residual) mode in the kernels
        direct = np.concatenate([direct, a_res[:, 3:]], axis=1)
    return a_res, direct


def as_residual(s: Settings, obs: np.ndarray, rec: np.ndarray, a_res: np.ndarray, prev_res: np.ndarray) -> None:
    """In place: the previous-action entries of ``obs`` and the action-rate reward of ``rec`` (N rows)
    from the residuals, after a kernel step whose action-rate term was zero (given prev = action)."""
    i = s.action_obs_index
    obs[:, i:i + 3] = a_res[:, :3]
    rate = -s.e[K.E_W_RATE] * np.sum((a_res - prev_res) ** 2, axis=1)
    rec[:, K.R_REWARD] += rate
    rec[:, K.R_REW_RATE] = rate


def with_integral(s: Settings, base, obs: np.ndarray, rows=slice(None)) -> np.ndarray:
    """``obs`` (N, d) with the base's integrator state of envs ``rows`` appended (observe_integral)."""
    if not s.extra_high.shape[0]:
        return obs
    z = np.clip(base.ctrl.z[rows], -s.extra_high, s.extra_high).astype(np.float32)
    return np.concatenate([obs, z], axis=1)
