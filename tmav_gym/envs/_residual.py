"""``residual_base="paper+I+FF"`` (or ``"paper+I+FF+DOB"``): the residual added to paper+I+FF's command
(with the disturbance observer's feed-forward), computed outside the kernels.

The base is :class:`~tmav_gym.envs.baseline.ObservedIntegralFeedforward` on the observation the
env returned last (exactly what ``tmav evaluate``'s paper+I+FF baseline computes from it); the sum
``T_base + residual_scale * a`` goes to the kernels as the direct-mode action that commands it
(``direct_action``: the saturated sum, as residual mode's command is saturated). Then the
observation's "previous action" entries, the action-rate reward and ``info["action"]`` are made
the residual's again, so the env reads as residual mode does. With ``observe_integral`` the
base's integrator state is appended to the observation. With a winch and ``drum_base="tension"``
the drum's base is the tension law (``control.winch.TensionController``) on the observed load
cell, and its sum with ``drum_residual_scale * a[3]`` goes to the kernels as a direct drum action
too. Shared by the single and the batched env, on (N, ...) arrays.
"""

from __future__ import annotations

import numpy as np

from ..control.disturbance import DEFAULT_TAU
from ..control.winch import TensionController, distance_from_obs
from . import _kernels as K
from ._settings import Settings
from .baseline import ObservedIntegralFeedforward


class ResidualBase:
    """The base of N envs' residuals from their observations: paper+I+FF's thrust vector
    (``thrust_law``) and, with ``drum_base="tension"``, the tension law's drum speed
    (``tension_law``; None otherwise). ``reset(mask)`` restarts both in the envs of ``mask``."""

    def __init__(self, s: Settings, num_envs: int):
        tau = DEFAULT_TAU if s.residual_base == "paper+I+FF+DOB" else None
        self.thrust_law = ObservedIntegralFeedforward(s, num_envs, disturbance_tau=tau)
        self.tension_law = None
        if s.drum_base == "tension":
            self.tension_law = TensionController(num_envs, s.ctrl_dt, s.cfg.winch.speed_max)
            self.i_tension = list(s.obs_names).index("drum load cell (N)")

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.thrust_law.reset(mask)
        if self.tension_law is not None:
            self.tension_law.reset(mask)

    def thrust(self, obs: np.ndarray) -> np.ndarray:
        """(N, 3) paper+I+FF thrust vectors (N, world); advances its integrators."""
        return self.thrust_law.thrust(obs)

    def drum_speed(self, obs: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(N,) the tension law's drum speeds (m/s) at the observed load cell; advances its integrators."""
        o = np.asarray(obs, dtype=np.float64)
        _, rate = distance_from_obs(o, targets, self.thrust_law.i_err, self.thrust_law.i_vel)
        return self.tension_law.speed(o[:, self.i_tension], rate)


def direct_actions(s: Settings, base: ResidualBase, last_obs: np.ndarray, actions: np.ndarray,
                   targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(clipped residuals, the direct actions commanding base + scale * residual); advances the base.
    ``targets``: the (N, 3) r_d of the envs (the tension law reads the distance from the anchor)."""
    a_res = np.clip(actions, -1.0, 1.0)
    cmd = base.thrust(last_obs) + s.e[K.E_RESIDUAL_SCALE] * a_res[:, :3]
    base.thrust_law.applied(cmd)  # what flies: the disturbance observer's thrust (paper+I+FF+DOB)
    direct = np.array([K.direct_action(t, s.c) for t in cmd])
    if base.tension_law is not None:  # the drum too in direct mode (``Settings.e_direct``)
        speed = base.drum_speed(last_obs, targets) + s.kwargs["drum_residual_scale"] * a_res[:, 3]
        direct = np.concatenate([direct, np.clip(speed / s.cfg.winch.speed_max, -1.0, 1.0)[:, None]], axis=1)
    elif s.winch:  # the drum entry keeps its own (residual) mode in the kernels: the length law
        direct = np.concatenate([direct, a_res[:, 3:]], axis=1)
    return a_res, direct


def as_residual(s: Settings, obs: np.ndarray, rec: np.ndarray, a_res: np.ndarray, prev_res: np.ndarray) -> None:
    """In place: the previous-action entries of ``obs`` and the action-rate reward of ``rec`` (N rows)
    from the residuals, after a kernel step whose action-rate term was zero (given prev = action)."""
    i = s.action_obs_index
    obs[:, i:i + 3] = a_res[:, :3]
    if s.drum_base == "tension":
        j = s.obs_names.index("previous drum action")
        obs[:, j] = a_res[:, 3]
    rate = -s.e[K.E_W_RATE] * np.sum((a_res - prev_res) ** 2, axis=1)
    rec[:, K.R_REWARD] += rate
    rec[:, K.R_REW_RATE] = rate


def with_integral(s: Settings, base, obs: np.ndarray, rows=slice(None)) -> np.ndarray:
    """``obs`` (N, d) with the base's integrator state of envs ``rows`` appended (observe_integral)."""
    if not s.extra_high.shape[0]:
        return obs
    z = np.clip(base.thrust_law.ctrl.z[rows], -s.extra_high, s.extra_high).astype(np.float32)
    return np.concatenate([obs, z], axis=1)
