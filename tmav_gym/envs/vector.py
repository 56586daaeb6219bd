"""Batched hover envs: N environments as arrays, advanced by one ``_kernels.step_batch`` call.

:class:`HoverBatch` is the engine (no Gymnasium or SB3 API): per-env arrays, per-env
``np.random.Generator`` seeded like a single env, and the step as one call over blocks of envs
(``step_batch``: prepare -> physics -> observe per env, each block compiled, the blocks on several
threads), with no Python loop over envs in a step.
Resets (sampling wind, target, start and noise) loop in Python over the envs being reset; they are rare
(once per episode per env), and Gymnasium's autoresets sample theirs between the step's compiled
blocks, while the other threads run blocks.

:class:`TetheredHoverVectorEnv` is the Gymnasium ``VectorEnv`` (the ids' ``vector_entry_point``,
``AutoresetMode.NEXT_STEP``); ``tmav_gym.envs.sb3_vec.TetheredHoverSB3VecEnv`` is the
stable-baselines3 ``VecEnv`` on the same engine.

Seeding: ``reset(seed=s)`` seeds env ``i`` with ``s + i``, exactly as a single
:class:`TetheredHoverEnv` reset with seed ``s + i`` (same generator, same draws in the same
order), so env ``i`` of the batch follows the single env's trajectory; later autoresets continue
each env's own generator, as repeated ``reset()`` calls of a single env do.
"""

from __future__ import annotations

import copy
from functools import partial
from typing import Any, Callable, Iterator, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import sim
from ..physics.params import N_WIND, state_size
from . import _kernels as K
from . import _residual
from ._info import RENDER_MODES, check_render_mode, info_row, render_fps, reset_info, step_info
from ._settings import Episode, Settings, build_settings, sample_episode
from ._threads import ThreadChoice
from .tethered_hover import EpisodeLengthSpec, settings_for_options

__all__ = ["HoverBatch", "TetheredHoverVectorEnv"]

_PHYSICS_ERRORS = (ArithmeticError,)


class HoverBatch:
    """The state of N hover envs sharing one :class:`Settings`, and their batched step."""

    def __init__(self, num_envs: int, settings: Settings):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"TetheredHover: keyword 'num_envs' must be a positive integer, got {num_envs!r}")
        s = self.s = settings
        N = self.num_envs = int(num_envs)
        m = state_size(s.n, s.winch)
        self.states = np.zeros((N, m))
        self.states[:, 6] = 1.0
        self.steps = np.zeros(N, dtype=np.int64)
        self.prev_actions = np.zeros((N, s.act_dim))
        self.armed = np.zeros(N, dtype=np.bool_)
        self.err2_sum = np.zeros(N)
        self.ep_return = np.zeros(N)
        self.targets = np.tile(s.target, (N, 1))
        self.winds = np.zeros((N, N_WIND))
        self.gusts = np.zeros((N, 0, 3))
        rows = s.n_steps + 1 if s.noise_on else 1
        self.noise = np.zeros((N, rows, s.obs_dim), dtype=np.float32)
        self.rngs: list[np.random.Generator | None] = [None] * N
        self.seeds: list[int | None] = [None] * N
        self._zeros_n3 = np.zeros((N, 3))
        self._zero_rows = np.zeros(N, dtype=np.int64)
        self._n_rows = rows
        self.threads = ThreadChoice(N)  # serial or parallel steps, whichever has lately been faster
        # residual_base="paper+I+FF": every env's integrator and load-cell filter, and the observations they read
        self.base = None
        if s.base_in_python:
            self.base = _residual.ResidualBase(s, N)
        self.last_obs = np.zeros((N, s.obs_dim), dtype=np.float32)

    # ---- resets ------------------------------------------------------------------------------

    def _store_gusts(self, i: int, g: np.ndarray) -> None:
        k = self.gusts.shape[1]
        if g.shape[0] > k:  # grow: pad the others by holding their last sample (zeros if none)
            new = np.zeros((self.num_envs, g.shape[0], 3))
            new[:, :k] = self.gusts
            if k > 0:
                new[:, k:] = self.gusts[:, k - 1:k]
            self.gusts = new
            k = g.shape[0]
        m = g.shape[0]
        self.gusts[i, :m] = g
        self.gusts[i, m:] = g[m - 1] if m > 0 else 0.0

    def reset_envs(self, idx: Sequence[int] | np.ndarray, seeds: Sequence[int | None] | None = None,
                   options: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start new episodes in envs ``idx``; returns their (obs, rec, nodes) rows."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        s, _ = settings_for_options(self.s, options)
        episodes = [self.sample_episode(i, s, None if seeds is None else seeds[j]) for j, i in enumerate(idx)]
        return self.start_episodes(idx, episodes, s)

    def sample_episode(self, i: int, s: Settings, seed: int | None = None) -> Episode:
        """Env i's next episode from its generator (seeded anew with ``seed``); writes no per-env
        array but the generator's, so it may run while a step is under way (``autoreset_jobs``)."""
        if seed is not None or self.rngs[i] is None:
            self.rngs[i], self.seeds[i] = seeding.np_random(seed)
        return sample_episode(self.rngs[i], s)

    def autoreset_jobs(self, idx: np.ndarray, episodes: list) -> Iterator[Callable[[], None]]:
        """Jobs that sample envs ``idx``'s next episodes into ``episodes`` (an error is stored in its
        place, for ``start_episodes`` to raise): for a step to run between its blocks (``step``)."""
        def job(j: int, i: int) -> None:
            try:
                episodes[j] = self.sample_episode(i, self.s)
            except Exception as err:  # raised by start_episodes, not inside the step's threads
                episodes[j] = err
        return (partial(job, j, int(i)) for j, i in enumerate(idx))

    def start_episodes(self, idx: np.ndarray, episodes: list, s: Settings | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Envs ``idx`` begin ``episodes`` (``sample_episode``'s); returns their (obs, rec, nodes) rows."""
        s = self.s if s is None else s
        for err in episodes:
            if isinstance(err, Exception):
                raise err
        for i, ep in zip(idx, episodes):
            self.states[i] = ep.state
            self.targets[i] = ep.target
            self.winds[i] = ep.wind
            self._store_gusts(i, ep.gusts)
            if s.noise_on:
                self.noise[i] = ep.noise
            self.armed[i] = ep.armed
        self.steps[idx] = 0
        self.prev_actions[idx] = 0.0
        self.err2_sum[idx] = 0.0
        self.ep_return[idx] = 0.0
        k = idx.shape[0]
        st = self.states[idx]
        zeros = np.zeros((k, 3))
        no_action = np.zeros((k, s.act_dim))
        obs, rec, nodes = K.observe_batch(st, st.copy(), np.zeros(k), s.p, s.c, self.winds[idx], self.gusts[idx], s.n,
                                          self.targets[idx], no_action, no_action, zeros, self.noise[idx, :1],
                                          np.zeros(k, dtype=np.int64), s.noise_std, s.obs_high, s.e, self.armed[idx],
                                          np.full(k, s.n_steps, dtype=np.int64))
        rec[:, K.R_THRUST:K.R_THRUST + 3] = 0.0
        if self.base is not None:
            mask = np.zeros(self.num_envs, dtype=np.bool_)
            mask[idx] = True
            self.base.reset(mask)
            self.last_obs[idx] = obs
            obs = _residual.with_integral(s, self.base, obs, idx)
        return obs, rec, nodes

    # ---- the step ----------------------------------------------------------------------------

    def check_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float64)
        d = self.s.act_dim
        if a.shape != (self.num_envs, d):
            if a.size != self.num_envs * d:
                raise ValueError(f"TetheredHover: actions must have shape ({self.num_envs}, {d}), got {a.shape}")
            a = a.reshape(self.num_envs, d)
        if np.isnan(a).any():
            bad = np.flatnonzero(np.isnan(a).any(axis=1))
            raise ValueError(f"TetheredHover: actions contain NaN (envs {bad.tolist()})")
        return a

    def _advance_each(self, prev, cmd, times, drum):
        s = self.s
        out = np.empty_like(prev)
        for i in range(self.num_envs):
            try:
                out[i] = sim.advance(prev[i], cmd[i], times[i], s.h, s.n_substeps, s.p, s.c, self.winds[i],
                                     self.gusts[i], s.n, s.integrator, s.accurate_substeps,
                                     None if drum is None else drum[i:i + 1])
            except _PHYSICS_ERRORS:
                out[i] = np.nan
        return out

    def step(self, actions, between: Iterator[Callable[[], None]] | None = None):
        """Advance all envs one control step. Returns (obs, rec, nodes, reward, terminated, truncated);
        updates the per-env arrays (the caller resets finished envs). ``between``: Python jobs run
        between the compiled blocks (``_threads.run_blocks``), some perhaps left in it after."""
        s = self.s
        a = self.check_actions(actions)
        prev = self.states
        steps1 = self.steps + 1
        times = self.steps * s.ctrl_dt
        times1 = steps1 * s.ctrl_dt
        rows = np.minimum(steps1, self._n_rows - 1) if s.noise_on else self._zero_rows
        remaining = np.maximum(s.n_steps - steps1, 0)
        e, prev_a = s.e, self.prev_actions
        if self.base is not None:  # the kernels run the commands base + residual in direct mode
            a_res, a = _residual.direct_actions(s, self.base, self.last_obs, a, self.targets)
            e, prev_a = s.e_direct, a  # prev = action: the kernel's action-rate term is 0
        try:
            new, a_clip, cmd, obs, rec, nodes = self.threads.run(
                K.step_batch, a, prev, times, times1, s.h, s.n_substeps, s.p, s.c, self.winds, self.gusts, s.n,
                s.integrator, s.accurate_substeps, self.targets, e, prev_a, self.noise, rows,
                s.noise_std, s.obs_high, self.armed, remaining, between=between)
        except _PHYSICS_ERRORS:
            new, a_clip, obs, rec, nodes = self._step_guarded(a, prev, times, times1, rows, remaining, e, prev_a)
        if self.base is not None:
            _residual.as_residual(s, obs, rec, a_res, self.prev_actions)
            a_clip = a_res
            self.last_obs = obs.copy()
            obs = _residual.with_integral(s, self.base, obs)
        self.states = new  # rows that were not finite were rolled back
        self.prev_actions = a_clip
        self.steps = steps1
        self.armed = rec[:, K.R_ARMED] != 0.0
        self.err2_sum += rec[:, K.R_ERR2]
        reward = rec[:, K.R_REWARD].copy()
        self.ep_return += reward
        terminated = rec[:, K.R_TERMINATED] != 0.0
        truncated = steps1 >= s.n_steps
        return obs, rec, nodes, reward, terminated, truncated

    def _physics_args(self, a, prev, times, e):
        """(clipped actions, the arguments of ``sim.advance_batch`` before its thread count, the drum
        commands or None) of kernel-mode actions ``a`` from the states ``prev`` at ``times``."""
        s = self.s
        a_clip, cmd = K.prepare_batch(a, prev, self.targets, s.c, e)
        drum = None
        if s.winch:
            drum = np.array([K.drum_command(a_clip[i], prev[i], s.n, e, s.p) for i in range(self.num_envs)])
        args = (prev, cmd, times, s.h, s.n_substeps, s.p, s.c, self.winds, self.gusts, s.n, s.integrator,
                s.accurate_substeps)
        return a_clip, args, drum

    def physics_inputs(self, actions) -> tuple[tuple, np.ndarray | None]:
        """What the next ``step(actions)`` hands the physics, from the current state, changing nothing (a
        residual base advances a copy of itself): (the arguments of ``sim.advance_batch`` before its
        thread count, the drum commands or None). ``sim.advance_batch(*args, n_threads, drum)`` then
        gives the states that step reaches; benchmarks time the physics alone with it."""
        s = self.s
        a, e = self.check_actions(actions), s.e
        if self.base is not None:
            _, a = _residual.direct_actions(s, copy.deepcopy(self.base), self.last_obs, a, self.targets)
            e = s.e_direct
        _, args, drum = self._physics_args(a, self.states, self.steps * s.ctrl_dt, e)
        # copies: a later reset rewrites the per-env arrays in place
        return tuple(x.copy() if isinstance(x, np.ndarray) else x for x in args), drum

    def _step_guarded(self, a, prev, times, times1, rows, remaining, e, prev_actions):
        """Rare path (an arithmetic error inside ``step_batch``): the step in three calls, the physics
        and the readout each guarded per env, as the single env's ``_step_guarded`` does."""
        s = self.s
        a_clip, physics, drum = self._physics_args(a, prev, times, e)
        cmd = physics[1]
        try:
            def advance(*args):  # the run's thread count is appended to args; the drum commands go after it
                return sim.advance_batch(*args, drum)

            new = self.threads.run(advance, *physics, learn=False)
        except _PHYSICS_ERRORS:
            new = self._advance_each(prev, cmd, times, drum)
        args = (prev, times1, s.p, s.c, self.winds, self.gusts, s.n, self.targets, a_clip, prev_actions, cmd,
                self.noise, rows, s.noise_std, s.obs_high, e, self.armed, remaining)
        try:
            obs, rec, nodes = K.observe_batch(new, *args)
        except _PHYSICS_ERRORS:
            obs, rec, nodes = self._observe_each(new, *args)
        if drum is not None:
            rec[:, K.R_DRUM_CMD] = drum
        return new, a_clip, obs, rec, nodes

    def _observe_each(self, new, prev, *rest):
        """Rare path: an arithmetic error in the batched readout; find the env(s), mark them non-finite."""
        out = []
        for i in range(self.num_envs):
            sl = slice(i, i + 1)
            sub = [x[sl] if isinstance(x, np.ndarray) and x.ndim >= 1 and x.shape[0] == self.num_envs else x
                   for x in rest]
            try:
                out.append(K.observe_batch(new[sl], prev[sl], *sub))
            except _PHYSICS_ERRORS:
                bad = np.full_like(new[sl], np.nan)
                out.append(K.observe_batch(bad, prev[sl], *sub))
                new[i] = bad[0]
        return tuple(np.concatenate([o[k] for o in out]) for k in range(3))

    def episode_rms(self, idx) -> np.ndarray:
        """``sqrt(mean over steps of |e|^2 / 3)`` so far for envs ``idx``."""
        return np.sqrt(self.err2_sum[idx] / np.maximum(self.steps[idx], 1))

    def baseline_actions(self) -> np.ndarray:
        """The paper's controller on every env's true state, as actions (float64 (N, 3))."""
        return K.baseline_actions_batch(self.states, self.targets, self.s.c, self.s.e)


def batch_reset_info(b: HoverBatch, rec: np.ndarray, nodes: np.ndarray) -> dict[str, Any]:
    """The single env's reset info keys as (N, ...) arrays."""
    return reset_info(bool(b.s.cfg.tethered), rec, nodes, b.steps * b.s.ctrl_dt, b.targets, winch=b.s.winch)


def batch_step_info(b: HoverBatch, rec: np.ndarray, nodes: np.ndarray) -> dict[str, Any]:
    """The single env's step info keys as (N, ...) arrays, after ``b.step`` (and any resets)."""
    return step_info(bool(b.s.cfg.tethered), rec, nodes, b.steps * b.s.ctrl_dt, b.targets, b.prev_actions.copy(),
                     b.episode_rms(slice(None)), b.ep_return.copy(), b.steps.copy(), winch=b.s.winch)


class BatchAccessors:
    """What both batched env classes expose of their ``HoverBatch`` (``self._batch``) and
    ``Settings`` (``self._s``)."""

    _s: Settings
    _batch: HoverBatch

    @property
    def settings(self) -> Settings:
        return self._s

    @property
    def states(self) -> np.ndarray:
        """True simulator states (N, m), float64 (the live array; do not modify)."""
        return self._batch.states

    @property
    def targets(self) -> np.ndarray:
        return self._batch.targets

    @property
    def obs_names(self) -> list[str]:
        return list(self._s.obs_names)

    @property
    def max_steps(self) -> int:
        return self._s.n_steps

    def baseline_actions(self) -> np.ndarray:
        """The paper's controller on every env's true state, as actions (float64 (N, 3))."""
        return self._batch.baseline_actions()

    def _render_frames(self, info: dict[str, Any] | None, envs) -> list:
        """Frames of envs ``envs`` from a batched info (the renderer is made on first use)."""
        if not info:
            raise gym.error.ResetNeeded("TetheredHover: call reset() before render()")
        if self._renderer is None:
            from ..render import make_renderer  # matplotlib / rerun only when rendering

            self._renderer = make_renderer(self.render_mode, self._s, *self._render_size)
        return [self._renderer(info_row(info, i)) for i in envs]


class TetheredHoverVectorEnv(EpisodeLengthSpec, BatchAccessors, VectorEnv):
    """``num_envs`` :class:`~tmav_gym.envs.TetheredHoverEnv` s in one batch (Gymnasium ``VectorEnv``).

    ``gymnasium.make_vec("TetheredHover-v0", num_envs=N, vectorization_mode="vector_entrypoint",
    **kwargs)`` or ``TetheredHoverVectorEnv(num_envs=N, **kwargs)``; the keywords are the single
    env's. Observations (N, d) float32, actions (N, 3), rewards (N,) float64.

    Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium 1.x default). The step on which env ``i``
    terminates or truncates returns its final observation; the next ``step`` ignores its action,
    resets it and returns the first observation of the new episode with reward 0 and
    terminated = truncated = False.

    ``info``: the single env's keys as (N, ...) arrays, each with a boolean ``"_key"`` mask
    (Gymnasium's convention; all True after a step, the reset envs after a reset);
    ``tether_nodes`` is (N, n, 3) ((N, 0, 3) in free flight). ``episode_rms_error``,
    ``episode_return`` and ``episode_length`` are each env's episode so far: on the step where an
    env finishes, its whole episode's. ``reset(seed=s)`` seeds env i with s + i (a list gives one
    seed per env); ``options={"reset_mask": mask}`` resets only some envs, other options are the
    single env's reset options.

    ``render_mode="rgb_array"``: ``render()`` returns a tuple of one frame per env (as
    ``SyncVectorEnv`` does); ``"human"`` shows env 0 live.

    The true states are ``env.states`` (N, m); the paper's controller on them is
    ``env.baseline_actions()``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": list(RENDER_MODES)}

    def __init__(self, num_envs: int = 8, config: Any = None, render_mode: str | None = None, *, width: int = 480,
                 height: int = 480, **kwargs: Any):
        self.render_mode = check_render_mode(render_mode)
        self._s = build_settings(config, **kwargs)
        self._batch = HoverBatch(num_envs, self._s)
        self.num_envs = self._batch.num_envs
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": list(RENDER_MODES),
                         "render_fps": render_fps(self._s.ctrl_dt)}
        self._render_size = (width, height)
        self._renderer = None
        self._last_info: dict[str, Any] | None = None  # kept only when rendering
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self._s.act_dim,), dtype=np.float32)
        high32 = self._s.space_high.astype(np.float32)
        self.single_observation_space = spaces.Box(-high32, high32, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._obs = np.zeros((self.num_envs, self._s.space_high.shape[0]), dtype=np.float32)
        self._has_reset = False

    def thrust_to_action(self, thrust_vectors) -> np.ndarray:
        t = np.asarray(thrust_vectors, dtype=np.float64).reshape(-1, 3)
        return np.stack([K.direct_action(row, self._s.c) for row in t])

    # ---- Gymnasium API -------------------------------------------------------------------------

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        N = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            idx = np.arange(N)
        else:
            mask = np.asarray(mask, dtype=np.bool_)
            if mask.shape != (N,):
                raise ValueError(f"TetheredHover: options['reset_mask'] must have shape ({N},), got {mask.shape}")
            idx = np.flatnonzero(mask)
        if seed is None:
            seeds = None
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + int(i) for i in idx]
        else:
            seed = list(seed)
            if len(seed) != N:
                raise ValueError(f"TetheredHover: reset seed list must have {N} entries, got {len(seed)}")
            seeds = [seed[i] for i in idx]
        obs, rec, nodes = self._batch.reset_envs(idx, seeds, options)
        self._obs[idx] = obs
        self._autoreset[idx] = False
        self._has_reset = True
        out_obs = self._obs.copy()
        full_rec = np.zeros((N, K.N_REC))
        full_rec[idx] = rec
        full_nodes = np.zeros((N, self._s.n, 3))
        full_nodes[idx] = nodes
        info = batch_reset_info(self._batch, full_rec, full_nodes)
        self._shown(info)
        m = np.zeros(N, dtype=np.bool_)
        m[idx] = True
        for key in list(info):
            info["_" + key] = m
        return out_obs, info

    def step(self, actions):
        if not self._has_reset:
            raise gym.error.ResetNeeded("TetheredHoverVectorEnv: call reset() before step()")
        b = self._batch
        r = np.flatnonzero(self._autoreset)  # NEXT_STEP: these envs ignore their action and start anew
        # their episodes are sampled while the other threads run the step's blocks
        episodes: list = [None] * r.size
        jobs = b.autoreset_jobs(r, episodes)
        obs, rec, nodes, reward, terminated, truncated = b.step(actions, between=jobs)
        for job in jobs:  # those the step left
            job()
        if r.size:
            o_r, rec_r, nodes_r = b.start_episodes(r, episodes)
            obs[r] = o_r
            rec[r] = rec_r
            rec[r, K.R_REW_RMS:K.R_REW_TERM + 1] = 0.0
            nodes[r] = nodes_r
            reward[r] = 0.0
            terminated[r] = False
            truncated[r] = False
        self._autoreset = terminated | truncated
        self._obs = obs
        info = batch_step_info(b, rec, nodes)
        self._shown(info)
        ones = np.ones(self.num_envs, dtype=np.bool_)
        for key in list(info):
            info["_" + key] = ones
        return obs.copy(), reward, terminated, truncated, info

    def _shown(self, info: dict[str, Any]) -> None:
        if self.render_mode is not None:  # nothing is kept or drawn otherwise
            self._last_info = info
            if self.render_mode == "human":
                self.render()

    def render(self):
        """One frame per env (``"rgb_array"``), or env 0 shown live (``"human"``, returns None)."""
        if self.render_mode is None:
            gym.logger.warn("TetheredHover: render() without a render_mode")
            return None
        if self.render_mode == "human":
            self._render_frames(self._last_info, [0])
            return None
        return tuple(self._render_frames(self._last_info, range(self.num_envs)))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        return f"<TetheredHoverVectorEnv num_envs={self.num_envs} tethered={self._s.cfg.tethered} n_nodes={self._s.n}>"
