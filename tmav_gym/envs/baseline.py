"""The paper's controller (eqs 18-25) as a policy with the stable-baselines3 ``predict`` interface,
and paper+I+FF's command from the observation (:class:`ObservedIntegralFeedforward`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.disturbance import DisturbanceObserver
from ..control.integral import IntegralFeedforwardController
from ..control.saturated import saturate_thrust_vector
from . import _kernels as K

__all__ = ["BaselinePolicy", "ObservedIntegralFeedforward"]


class ObservedIntegralFeedforward:
    """paper+I+FF (``tmav_gym.control.integral``) on N envs' observations: what ``tmav evaluate``'s
    ``paper+I+FF`` baseline plays and what ``residual_base="paper+I+FF"`` adds the residual to.

    ``thrust(obs)`` with (N, d) observations (float32 as the env gives them, any sensor noise
    included) returns the (N, 3) thrust vectors (N, world) and advances every env's integrator and
    load-cell filter by one control step; ``reset(mask)`` restarts the envs in ``mask`` (all when
    None), as at an episode's start. It reads the position error, the velocity, the attitude
    (matrix or quaternion) and the load cell of ``settings.obs_names``. ``gains``: keywords of
    ``IntegralFeedforwardController`` (none: the shipped paper+I+FF). ``disturbance_tau`` (s): also
    feed forward a disturbance observer's estimate of the rest of the force on the vehicle
    (``tmav_gym.control.disturbance``, paper+I+FF+DOB). ``actions`` tells the observer the command
    flown; a caller of ``thrust`` that flies another command (a residual on top) tells it with
    ``applied``.
    """

    def __init__(self, settings: Any, num_envs: int, disturbance_tau: float | None = None, **gains: float):
        self.c = settings.c
        self.ctrl = IntegralFeedforwardController(settings.c, settings.ctrl_dt, num_envs, **gains)
        self.observer = None
        if disturbance_tau is not None:
            self.observer = DisturbanceObserver(settings.c, settings.ctrl_dt, num_envs, disturbance_tau)
        names = list(settings.obs_names)
        self.i_err = names.index("position error x (m)")
        self.i_vel = names.index("velocity x (m/s)")
        self.matrix = "R[0,0] (body X_B axis, world x)" in names
        self.i_att = names.index("R[0,0] (body X_B axis, world x)" if self.matrix else "quaternion w")
        self.i_force = names.index("load cell force x_B (N)")

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.ctrl.reset(mask)
        if self.observer is not None:
            self.observer.reset(mask)

    def rotation(self, o: np.ndarray) -> np.ndarray:
        """(N, 3, 3) body -> world rotation matrices from float64 observations."""
        if self.matrix:  # 9 entries, column by column
            return o[:, self.i_att:self.i_att + 9].reshape(-1, 3, 3).transpose(0, 2, 1)
        w, x, y, z = (o[:, self.i_att + k] for k in range(4))
        return np.stack([
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ], axis=1)

    def thrust(self, obs: np.ndarray, extra_force: np.ndarray | None = None) -> np.ndarray:
        """``extra_force`` (N, 3; N, world): another force known to act on the vehicle, cancelled
        with the tether's (e.g. the wind's drag in a bound that knows the wind)."""
        o = np.asarray(obs, dtype=np.float64)
        R = self.rotation(o)
        velocity = o[:, self.i_vel:self.i_vel + 3]
        f_world = np.einsum("nij,nj->ni", R, o[:, self.i_force:self.i_force + 3])  # the load cell reads S_B
        if self.observer is not None:
            f_world = f_world + self.observer.update(velocity, R, f_world)
        if extra_force is not None:
            f_world = f_world + extra_force
        return self.ctrl.thrust_vector(o[:, self.i_err:self.i_err + 3], velocity, f_world, R[:, 2, 2])

    def applied(self, thrust: np.ndarray) -> None:
        """The (N, 3) thrust commands the vehicles fly this step (saturated here), for the observer."""
        if self.observer is not None:
            self.observer.applied(np.array([saturate_thrust_vector(t, self.c) for t in np.asarray(thrust, dtype=np.float64)]))

    def actions(self, obs: np.ndarray, extra_force: np.ndarray | None = None) -> np.ndarray:
        """``thrust(obs, extra_force)`` as direct-mode actions (float64 (N, 3)), the command flown."""
        thrust = self.thrust(obs, extra_force)
        self.applied(thrust)
        return np.array([K.direct_action(t, self.c) for t in thrust])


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
