"""The batched hover env as a stable-baselines3 ``VecEnv`` (SB3 2.x rejects Gymnasium vector envs)."""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from . import _kernels as K
from ._info import check_render_mode, info_row
from ._settings import build_settings
from .vector import BatchAccessors, HoverBatch, batch_reset_info, batch_step_info

__all__ = ["TetheredHoverSB3VecEnv"]


class TetheredHoverSB3VecEnv(BatchAccessors, VecEnv):
    """``num_envs`` hover envs in one batch, with SB3's ``VecEnv`` API (``DummyVecEnv`` semantics).

    ``TetheredHoverSB3VecEnv(num_envs=8, **kwargs)`` with the single env's keywords, plus
    ``info_keys="minimal"`` (default) or ``"full"``.

    * ``reset()`` seeds env i with ``seed + i`` after ``vec_env.seed(seed)`` (SB3's convention),
      exactly like a single env reset with that seed; otherwise each env continues its generator.
    * ``step_wait()`` returns float32 rewards and ``dones = terminated | truncated``; a finished env
      is reset at once (same step) and its ``infos[i]`` carries ``terminal_observation`` (the final
      observation), ``TimeLimit.truncated`` (truncated and not terminated), ``episode`` =
      ``{"r": return, "l": length, "t": seconds since creation}`` as ``Monitor`` writes it (so SB3
      logs ``ep_rew_mean`` / ``ep_len_mean`` without a ``VecMonitor``), ``episode_rms_error`` and the
      termination flags (``crashed``, ``out_of_bounds``, ``nonfinite``).
    * The other envs' info dicts are empty with ``info_keys="minimal"`` (cheap); ``"full"`` fills
      every dict with the single env's keys (views into the batch arrays; costs ~N x 20 dict
      entries a step). Every step, ``vec_env.last_info`` holds all keys as (N, ...) arrays anyway.
    * ``states`` (N, m) are the true simulator states; ``baseline_actions()`` the paper's
      controller on them (see ``BaselinePolicy``).
    * ``render_mode="rgb_array"``: ``get_images()`` gives one frame per env, so SB3's
      ``render()`` and ``VecVideoRecorder`` work; ``"human"``: ``render()`` shows env 0 live.
    """

    def __init__(self, num_envs: int = 8, config: Any = None, *, info_keys: str = "minimal",
                 render_mode: str | None = None, width: int = 480, height: int = 480, **kwargs: Any):
        if info_keys not in ("minimal", "full"):
            raise ValueError(f"TetheredHover: keyword 'info_keys' must be 'minimal' or 'full', got {info_keys!r}")
        self.render_mode = check_render_mode(render_mode)  # read by VecEnv.__init__ through get_attr
        self._s = build_settings(config, **kwargs)
        self._batch = HoverBatch(num_envs, self._s)
        self._full_info = info_keys == "full"
        self._render_size = (width, height)
        self._renderer = None
        high32 = self._s.space_high.astype(np.float32)
        obs_space = spaces.Box(-high32, high32, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(self._s.act_dim,), dtype=np.float32)
        super().__init__(self._batch.num_envs, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self._t0 = time.time()
        self.last_info: dict[str, Any] = {}

    # ---- VecEnv API ---------------------------------------------------------------------------

    def reset(self):
        N = self.num_envs
        options = self._options[0] if self._options and all(o == self._options[0] for o in self._options) else None
        obs, rec, nodes = self._batch.reset_envs(np.arange(N), list(self._seeds), options or None)
        info = batch_reset_info(self._batch, rec, nodes)
        self.last_info = info
        self.reset_infos = [{} for _ in range(N)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        b = self._batch
        obs, rec, nodes, reward, terminated, truncated = b.step(self._actions)
        dones = terminated | truncated
        info = batch_step_info(b, rec, nodes)
        self.last_info = info
        N = self.num_envs
        if self._full_info:
            infos = [info_row(info, i) for i in range(N)]
        else:
            infos = [{} for _ in range(N)]
        if dones.any():
            d = np.flatnonzero(dones)
            rms = b.episode_rms(d)
            t = round(time.time() - self._t0, 6)
            for j, i in enumerate(d):
                inf = infos[i]
                inf["terminal_observation"] = obs[i].copy()
                inf["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                inf["episode"] = {"r": float(b.ep_return[i]), "l": int(b.steps[i]), "t": t}
                inf["episode_rms_error"] = float(rms[j])
                inf["crashed"] = bool(rec[i, K.R_CRASHED])
                inf["out_of_bounds"] = bool(rec[i, K.R_OUT_OF_BOUNDS])
                inf["nonfinite"] = bool(rec[i, K.R_NONFINITE])
            o_r, _, _ = b.reset_envs(d)
            obs[d] = o_r
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        """True only for SB3's ``Monitor``: the envs write its ``episode`` infos themselves (so
        ``evaluate_policy`` reads the true episode returns and does not warn)."""
        from stable_baselines3.common.monitor import Monitor

        flag = isinstance(wrapper_class, type) and issubclass(Monitor, wrapper_class)
        return [flag for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

    def render(self, mode: str | None = None):
        """SB3's ``render``; with ``render_mode="human"``, env 0 shown live."""
        if self.render_mode == "human" and mode in (None, "human"):
            self._render_frames(self.last_info, [0])
            return None
        return super().render(mode)

    def get_images(self):
        """One RGB frame per env of the last reset or step (``render_mode="rgb_array"``), else Nones."""
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return self._render_frames(self.last_info, range(self.num_envs))

    def __repr__(self) -> str:
        return f"<TetheredHoverSB3VecEnv num_envs={self.num_envs} tethered={self._s.cfg.tethered} n_nodes={self._s.n}>"
