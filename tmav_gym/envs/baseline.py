"""The paper's controller (eqs 18-25) as a policy with the stable-baselines3 ``predict`` interface."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _kernels as K

__all__ = ["BaselinePolicy"]


class _SubEnvs:
    """A vector of single hover envs (SB3's ``DummyVecEnv`` / ``SubprocVecEnv``, as ``make_vec_env``
    builds them, or Gymnasium's ``SyncVectorEnv`` / ``AsyncVectorEnv``), read through the vector's
    own call into its envs, so it works across processes too."""

    def __init__(self, vec: Any):
        self.vec = vec
        if hasattr(vec, "env_method"):  # SB3
            self._call = lambda name: vec.env_method(name)
            settings = vec.get_attr("settings", indices=[0])[0]
        else:  # Gymnasium
            self._call = lambda name: vec.call(name)
            settings = vec.get_attr("settings")[0]
        self.settings = settings

    def baseline_actions(self) -> np.ndarray:
        return np.stack(self._call("baseline_action"))


def _find_engine(env: Any) -> Any:
    """The hover env (or a vector of them) under any Gymnasium wrappers / SB3 VecEnv wrappers."""
    from .tethered_hover import TetheredHoverEnv
    from .vector import TetheredHoverVectorEnv

    seen = 0
    e = env
    while e is not None and seen < 64:
        seen += 1
        if isinstance(e, (TetheredHoverEnv, TetheredHoverVectorEnv)) or type(e).__name__ == "TetheredHoverSB3VecEnv":
            return e
        if type(e).__name__ in ("DummyVecEnv", "SubprocVecEnv", "SyncVectorEnv", "AsyncVectorEnv"):
            return _SubEnvs(e)
        nxt = getattr(e, "unwrapped", None)
        if nxt is not None and nxt is not e:
            e = nxt
            continue
        e = getattr(e, "venv", None) or getattr(e, "env", None)
    raise TypeError(f"BaselinePolicy: {env!r} is not (a wrapper of) a tmav_gym hover env or a vector of them")


class BaselinePolicy:
    """The paper's saturated position controller as a policy for the hover envs.

    ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, None)`` like an
    SB3 policy; works with a single env (obs (d,) -> action (3,)), with the batched envs and with
    vectors of single envs (SB3's ``make_vec_env``: ``DummyVecEnv`` / ``SubprocVecEnv``, under
    ``VecNormalize`` too; Gymnasium's ``SyncVectorEnv`` / ``AsyncVectorEnv``): obs (N, d) ->
    actions (N, 3).

    Exact (default): the controller is evaluated on the env's **true float64 state**, read through
    a reference to the unwrapped env (``env.unwrapped``, or the ``venv`` chain of SB3 wrappers such
    as ``VecNormalize``); ``obs`` is only used for its shape, so call ``predict`` with the
    observation the env has just returned. In direct mode the action is the inverse of the direct
    action map (``TetheredHoverEnv.thrust_to_action``) of the controller's thrust vector, returned
    as float64 so that it is not rounded to float32; mapping it back gives the controller's command
    to ~1e-15 relative (the trajectory matches ``action_mode="residual"`` with zero residual, which
    is the controller exactly, to well within 1e-9). In residual mode the action is zeros.

    ``from_obs=True``: reconstructs position (error + target), velocity and ``v_3`` from the
    observation instead (float32 and any sensor noise make it approximate); needs ``env`` only
    for its settings (or pass ``settings=`` from ``env.settings``).
    """

    def __init__(self, env: Any = None, *, from_obs: bool = False, settings: Any = None):
        self.from_obs = bool(from_obs)
        self._engine = None if env is None else _find_engine(env)
        if self._engine is None and not self.from_obs:
            raise ValueError("BaselinePolicy: pass the env (exact mode reads its true state), or from_obs=True with settings=")
        self._settings = settings if settings is not None else self._engine.settings
        self._batched = self._engine is not None and not hasattr(self._engine, "baseline_action")

    def predict(self, observation: Any = None, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        s = self._settings
        if self.from_obs:
            obs = np.asarray(observation, dtype=np.float32)
            single = obs.ndim == 1
            obs2 = obs.reshape(1, -1) if single else obs
            targets = np.tile(s.target, (obs2.shape[0], 1))
            act = K.baseline_actions_from_obs(obs2, targets, s.c, s.e, s.e[K.E_ATT_MATRIX] != 0.0)
            return (act[0] if single else act), None
        if self._batched:
            act = self._engine.baseline_actions()
            if observation is not None and np.ndim(observation) == 1 and act.shape[0] == 1:
                return act[0], None
            return act, None
        return self._engine.baseline_action(), None

    __call__ = predict
