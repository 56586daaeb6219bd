"""The policies that ``evaluate`` compares, all with one call: ``actions = policy.act(vec_env, obs)``.

- ``paper``: the paper's saturated controller (eqs 18-25), exact, on the env's true state
  (residual mode with zero residual);
- ``paper+I+FF``: the same law with integral action and tether-force feed-forward
  (``tmav_gym.control.integral``), from the observation (load cell, position error, velocity, v_3);
- ``paper+I+FF-tuned``: that law with the gains re-tuned on the wind-rejection task's validation
  seeds (``TUNED_IFF_GAINS``);
- ``paper+I+FF+DOB``: paper+I+FF with a disturbance observer's feed-forward (the rest of the force
  on the vehicle from the change of the observed velocity and the command flown:
  ``tmav_gym.control.disturbance``); the same observation, no wind sensor;
- a PPO policy saved by ``train_ppo.py`` (a directory with ``model.zip``, ``vecnormalize.pkl``
  and ``record.json``); one trained with ``[ppo] frame_stack = k`` sees the last k observations,
  so ``start`` begins a new stack and ``act`` needs the ``dones`` of the previous step.

Each policy says which env keywords it needs (``env_kwargs``), e.g. its action mode, and which
configuration it was trained for (``trained_for``: "free", "tethered", or None for either).

A saved policy that cannot be used raises ``PolicyError`` (or ``FileNotFoundError``); without
stable-baselines3 and torch it raises ``MissingExtraError``. ``USER_ERRORS`` are the errors that
``tmav train`` and ``tmav evaluate`` answer in one line.
"""

from __future__ import annotations

import importlib
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from tmav_gym.config import ConfigError

POLICY_FILES = ("model.zip", "vecnormalize.pkl", "record.json")
# paper+I+FF with its gains re-tuned on the validation seeds of TetheredWindRejection-v0
# (``python -m benchmarks.tethered_headroom``: the best of a grid over M_p, t_p and the integral pole)
TUNED_IFF = "paper+I+FF-tuned"
TUNED_IFF_GAINS = {"overshoot": 0.02, "peak_time_s": 1.4, "integral_pole_ratio": 0.25}
TRAIN_EXTRA = "pip install 'tmav-gym[train]'"
DOB_IFF = "paper+I+FF+DOB"


class PolicyError(ValueError):
    """A saved policy or model that cannot be used as asked: unreadable, or trained for another env."""


class MissingExtraError(ImportError):
    """A module of the ``train`` extra (stable-baselines3, torch, ...) is not installed."""


# mistakes in what a command was given (configs, paths, policies) or in what is installed: answered
# in one line with exit code 2; anything else is a bug and keeps its traceback
USER_ERRORS = (ConfigError, PolicyError, MissingExtraError, OSError)


def require_train_extra(*modules: str) -> None:
    """Raise ``MissingExtraError`` naming the extra to install if one of ``modules`` does not import."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise MissingExtraError(f"{name} is not installed ({exc}): {TRAIN_EXTRA}") from exc


def _reason(exc: Exception) -> str:
    return str(exc).partition("\n")[0] or type(exc).__name__


def read_record(path: Path) -> dict:
    """A saved policy's ``record.json``; one that is not JSON raises ``PolicyError``."""
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PolicyError(f"{path}: not a record written by tmav train ({exc})") from exc


def load_model(path: str | Path, **kwargs):
    """``PPO.load``; a file that is no readable SB3 model (or not for ``env``) raises ``PolicyError``."""
    require_train_extra("stable_baselines3")
    from stable_baselines3 import PPO

    try:
        return PPO.load(path, **kwargs)
    except (ValueError, pickle.UnpicklingError, EOFError) as exc:
        raise PolicyError(f"{path}: cannot be loaded as a PPO model ({_reason(exc)})") from exc


def load_normalization(path: str | Path, venv=None):
    """``VecNormalize.load`` of the observation/reward statistics, wrapping ``venv`` when given;
    unreadable statistics (or statistics for another observation shape) raise ``PolicyError``.
    Without an env they still normalise observations, all that a policy needs to act."""
    require_train_extra("stable_baselines3")
    try:
        with open(path, "rb") as fh:
            norm = pickle.load(fh)
        if venv is not None:
            norm.set_venv(venv)  # asserts the observation shape
    except (pickle.UnpicklingError, EOFError, ValueError, AssertionError) as exc:
        raise PolicyError(f"{path}: cannot be loaded as VecNormalize statistics ({_reason(exc)})") from exc
    return norm


class PaperPolicy:
    name = "paper"
    env_kwargs: dict[str, Any] = {"action_mode": "residual"}
    trained_for = None

    def start(self, vec_env) -> None:
        pass

    def act(self, vec_env, obs: np.ndarray, dones: np.ndarray | None = None) -> np.ndarray:
        return np.zeros((vec_env.num_envs, 3))


class IntegralFeedforwardPolicy:
    """``IntegralFeedforwardController`` playing the env in direct mode, from the observation.

    ``gains``: keywords of the controller (``overshoot``, ``peak_time_s``, ``integral_pole_ratio``,
    ...); none: its defaults, the shipped ``paper+I+FF``. Other gains are another policy, with its
    own ``name``."""

    env_kwargs: dict[str, Any] = {"action_mode": "direct", "attitude_obs": "matrix"}
    trained_for = None

    def __init__(self, name: str = "paper+I+FF", **gains: float):
        self.name = name
        self.gains = gains

    def start(self, vec_env) -> None:
        from tmav_gym.envs.baseline import ObservedIntegralFeedforward

        self.ctrl = ObservedIntegralFeedforward(vec_env.settings, vec_env.num_envs, **self.gains)

    def act(self, vec_env, obs: np.ndarray, dones: np.ndarray | None = None) -> np.ndarray:
        if dones is not None and dones.any():
            self.ctrl.reset(dones)
        return self.ctrl.actions(obs)


WINCH_LAWS = ("length", "tension")
POSITION_LAWS = ("paper", "paper+I+FF")
RAMP = "ramp"  # suffix: paper+I+FF tracks a set-point ramp (``tmav_gym.control.ramp``)
# the classical winch policies: a position law and a winch law (``tmav_gym.control.winch``), and
# paper+I+FF's with the ramp
WINCH_POLICIES = (tuple(f"{pos}+{law}" for pos in POSITION_LAWS for law in WINCH_LAWS)
                  + tuple(f"paper+I+FF+{law}+{RAMP}" for law in WINCH_LAWS))


class WinchLawPolicy:
    """A position law (the paper's, on the true state as ``paper``; or paper+I+FF from the
    observation) with a classical winch law on the drum (the length law or the tension law of
    ``tmav_gym.control.winch``), playing a winch env (``winch=True``) in direct mode: the drum entry
    is the law's speed over the drum's ``speed_max``. ``ramp_speed`` (m/s; paper+I+FF only): the
    position law tracks a reference moving from each episode's start to its target at that speed
    (``SetpointRamp``), so that a take-off climbs no faster than the drum pays out."""

    env_kwargs: dict[str, Any] = {"action_mode": "direct", "attitude_obs": "matrix", "winch": True}
    trained_for = "tethered"

    def __init__(self, position: str, law: str, ramp_speed: float | None = None):
        name = f"{position}+{law}" + ("" if ramp_speed is None else f"+{RAMP}")
        if name not in WINCH_POLICIES:
            raise PolicyError(f"a winch policy is one of {', '.join(WINCH_POLICIES)}, got {name}")
        self.position, self.law, self.ramp_speed = position, law, ramp_speed
        self.name = name

    def start(self, vec_env) -> None:
        from tmav_gym.control.ramp import SetpointRamp
        from tmav_gym.control.winch import TensionController
        from tmav_gym.envs.baseline import ObservedIntegralFeedforward

        s = vec_env.settings
        if not s.winch:
            raise PolicyError(f"policy {self.name!r} drives a winch: the env needs winch=True")
        names = list(s.obs_names)
        self.i_err = names.index("position error x (m)")
        self.i_vel = names.index("velocity x (m/s)")
        self.i_length = names.index("paid-out length (m)")
        self.i_tension = names.index("drum load cell (N)")
        w = s.cfg.winch
        self.speed_max, self.length_min, self.length_max = w.speed_max, w.length_min, w.length_max
        self.margin, self.gain = s.kwargs["slack_margin"], s.kwargs["length_gain"]
        self.iff = ObservedIntegralFeedforward(s, vec_env.num_envs) if self.position == "paper+I+FF" else None
        self.tension = TensionController(vec_env.num_envs, s.ctrl_dt, w.speed_max) if self.law == "tension" else None
        self.ramp = None if self.ramp_speed is None else SetpointRamp(vec_env.num_envs, s.ctrl_dt, self.ramp_speed)
        self.started = False

    def act(self, vec_env, obs: np.ndarray, dones: np.ndarray | None = None) -> np.ndarray:
        from tmav_gym.control.winch import distance_from_obs, length_law_speed

        if dones is not None and dones.any():
            for ctrl in (self.iff, self.tension):
                if ctrl is not None:
                    ctrl.reset(dones)
        o = np.asarray(obs, dtype=np.float64)
        if self.ramp is None:
            thrust = vec_env.baseline_actions()[:, :3] if self.iff is None else self.iff.actions(obs)
        else:
            thrust = self.iff.actions(self._on_ramp(vec_env, o, dones))
        dist, rate = distance_from_obs(o, vec_env.targets, self.i_err, self.i_vel)
        if self.tension is not None:
            speed = self.tension.speed(o[:, self.i_tension], rate)
        else:
            speed = np.array([length_law_speed(d, dr, length, self.margin, self.gain, self.length_min, self.length_max)
                              for d, dr, length in zip(dist, rate, o[:, self.i_length])])
        return np.concatenate([thrust, np.clip(speed / self.speed_max, -1.0, 1.0)[:, None]], axis=1)

    def _on_ramp(self, vec_env, o: np.ndarray, dones: np.ndarray | None) -> np.ndarray:
        """The observation with the position error and velocity taken against the ramp's reference
        (the envs whose episode starts now start their ramp where the vehicle is)."""
        err, vel = o[:, self.i_err:self.i_err + 3], o[:, self.i_vel:self.i_vel + 3]
        targets = np.asarray(vec_env.targets, dtype=np.float64)
        starting = None if not self.started else dones
        if not self.started or (dones is not None and dones.any()):
            self.ramp.reset(starting, err + targets, targets)
            self.started = True
        ref_pos, ref_vel = self.ramp.reference()
        shifted = o.copy()
        # the reference is the target exactly once it has arrived: the law's own observation then
        shifted[:, self.i_err:self.i_err + 3] = err + (targets - ref_pos)
        shifted[:, self.i_vel:self.i_vel + 3] = vel - ref_vel
        return shifted


class PPOPolicy:
    """A saved PPO policy: SB3 model + VecNormalize statistics + the env keywords it was trained with."""

    def __init__(self, path: str | Path):
        path = Path(path)
        missing = [f for f in POLICY_FILES if not (path / f).exists()]
        if missing:
            raise FileNotFoundError(f"{path}: not a saved policy (missing {', '.join(missing)}); "
                                    "a policy is paper, paper+I+FF, paper+I+FF-tuned, paper+I+FF+DOB or a directory written by tmav train")
        self.path = path
        self.record = read_record(path / "record.json")
        self.name = self.record.get("name", path.name)
        self.env_kwargs = dict(self.record["env_kwargs"])
        self.trained_for = "tethered" if self.record.get("tethered", True) else "free"
        # loaded now, so that an unreadable file is said before any episode runs
        self._model = load_model(path / "model.zip", device="cpu")
        self._norm = load_normalization(path / "vecnormalize.pkl")
        self._norm.training = False
        self._norm.norm_reward = False
        # policies saved before the option have no entry: they see the current observation only
        self.frame_stack = int(self.record.get("frame_stack", 1))

    def start(self, vec_env) -> None:
        check_layout(self.record, vec_env)
        if self.frame_stack > 1:  # the stack VecFrameStack kept in training, of the env's dtype as there
            n_obs = vec_env.observation_space.shape[-1]
            self._stack = np.zeros((vec_env.num_envs, self.frame_stack * n_obs), dtype=vec_env.observation_space.dtype)

    def act(self, vec_env, obs: np.ndarray, dones: np.ndarray | None = None) -> np.ndarray:
        model_obs = self._norm.normalize_obs(obs)
        if self.frame_stack > 1:
            # as VecFrameStack: shift the oldest out; an env that has just reset starts from zeros
            # (the means), not from the previous episode's end
            n_obs = model_obs.shape[-1]
            self._stack = np.roll(self._stack, -n_obs, axis=-1)
            if dones is not None:
                self._stack[np.asarray(dones, dtype=bool)] = 0
            self._stack[:, -n_obs:] = model_obs
            model_obs = self._stack
        action, _ = self._model.predict(model_obs, deterministic=True)
        return action


def check_layout(record: dict, vec_env) -> None:
    """Fail with the mismatch named if a saved policy's observation/action layout is not the env's."""
    s = vec_env.settings
    want_obs = list(record["obs_names"])
    have_obs = list(s.obs_names)
    if want_obs != have_obs:
        extra = [n for n in have_obs if n not in want_obs]
        lacking = [n for n in want_obs if n not in have_obs]
        detail = []
        if lacking:
            detail.append(f"the env lacks {lacking}")
        if extra:
            detail.append(f"the env adds {extra}")
        if not detail:
            detail.append("same entries in another order")
        raise PolicyError(
            f"policy {record.get('name')!r} was trained on a {len(want_obs)}-entry observation, "
            f"the env gives {len(have_obs)} entries: {'; '.join(detail)}"
        )
    if record["action_mode"] != s.action_mode:
        raise PolicyError(f"policy {record.get('name')!r} expects action_mode={record['action_mode']!r}, the env has {s.action_mode!r}")
    if tuple(record["action_shape"]) != tuple(vec_env.action_space.shape):
        raise PolicyError(f"policy {record.get('name')!r} expects actions of shape {record['action_shape']}, the env takes {vec_env.action_space.shape}")


def load_policy(spec: str):
    """``paper``, ``paper+I+FF``, ``paper+I+FF-tuned``, ``paper+I+FF+DOB``, a winch policy (``WINCH_POLICIES``, e.g.
    ``paper+I+FF+tension``) or a path to a saved PPO policy directory."""
    if spec == "paper":
        return PaperPolicy()
    if spec in ("paper+I+FF", "paper_iff"):
        return IntegralFeedforwardPolicy()
    if spec == TUNED_IFF:
        return IntegralFeedforwardPolicy(TUNED_IFF, **TUNED_IFF_GAINS)
    if spec == DOB_IFF:
        from tmav_gym.control.disturbance import DEFAULT_TAU

        return IntegralFeedforwardPolicy(DOB_IFF, disturbance_tau=DEFAULT_TAU)
    if spec in WINCH_POLICIES:
        from tmav_gym.control.ramp import DEFAULT_SPEED

        ramp = spec.endswith("+" + RAMP)
        position, law = spec.removesuffix("+" + RAMP).rsplit("+", 1)
        return WinchLawPolicy(position, law, DEFAULT_SPEED if ramp else None)
    return PPOPolicy(spec)
