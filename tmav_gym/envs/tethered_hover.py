"""The single-environment Gymnasium env: a tethered octocopter hovering in wind."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import sim
from ..physics.params import state_size
from . import _kernels as K
from . import _residual
from ._info import RENDER_MODES, check_render_mode, render_fps, reset_info, step_info
from ._settings import DEFAULTS, SENSOR_NOISE_DEFAULTS, Episode, Settings, build_settings, sample_episode
from .wind import make_wind

__all__ = ["TetheredHoverEnv", "DEFAULTS", "SENSOR_NOISE_DEFAULTS"]

_PHYSICS_ERRORS = (ArithmeticError,)
_RESET_OPTIONS = ("wind", "turbulence", "start")


def settings_for_options(s: Settings, options: dict | None) -> tuple[Settings, dict]:
    """A shallow copy of ``s`` with the per-reset ``options`` applied (``wind``, ``turbulence``, ``start``)."""
    if not options:
        return s, {}
    unknown = set(options) - set(_RESET_OPTIONS) - {"reset_mask"}
    if unknown:
        raise ValueError(f"TetheredHover.reset: unknown option(s) {sorted(unknown)}; known: {list(_RESET_OPTIONS)}")
    if not (set(options) & set(_RESET_OPTIONS)):
        return s, {}
    import copy

    s2 = copy.copy(s)
    if "wind" in options or "turbulence" in options:
        s2.wind_spec = make_wind(options.get("wind", s.kwargs["wind"]), options.get("turbulence", s.kwargs["turbulence"]))
    if "start" in options:
        if options["start"] not in ("near_target", "takeoff"):
            raise ValueError(f"TetheredHover.reset: option 'start' must be 'near_target' or 'takeoff', got {options['start']!r}")
        s2.start = options["start"]
    return s2, options


class EpisodeLengthSpec:
    """``spec.max_episode_steps`` that names the env's own episode length.

    The ids are registered without ``max_episode_steps``: the env truncates itself after
    ``episode_seconds``, and a ``TimeLimit`` of a fixed count would cut an episode made longer by
    that keyword. ``gymnasium.make`` then assigns a spec whose ``max_episode_steps`` is None; this
    fills in the env's ``max_steps`` instead, so that clients reading the spec see the real length.
    """

    _spec = None

    @property
    def spec(self):
        return self._spec

    @spec.setter
    def spec(self, value) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.max_steps)
        self._spec = value


class TetheredHoverEnv(EpisodeLengthSpec, gym.Env):
    r"""A tethered octocopter hovering in wind (Castro et al.'s tethered MAV), as a Gymnasium env.

    ## Description
    An octocopter (Table 1 of the paper: 2.132 kg) is tied to a ground anchor at the origin by a
    10 m elastic tether of lumped masses (Table 2; 9 nodes by default) and must hold the target
    position ``r_d = [0, 0, 10]`` m while a wind blows. The wind (one random sinusoid per episode
    by default, or the paper's cases, optionally with Dryden turbulence) acts on the frame and on
    every tether element. The agent commands the world-frame *thrust vector* ``f v`` (eq 18),
    held over a control step of ``ctrl_dt`` = 0.02 s; inside it the simulator runs an attitude
    loop that turns the body toward ``v`` and integrates the coupled vehicle + tether dynamics at
    ``sim.sim_dt`` = 0.002 s. With ``tethered=False`` (``FreeHover-v0``) the vehicle flies free.

    The paper's controller (eqs 18-25) is available as :class:`tmav_gym.envs.BaselinePolicy`
    and as the base of ``action_mode="residual"``.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``, a normalised world-frame thrust-vector command. Out-of-range
    values are clipped to [-1, 1] (the clipped action is ``info["action"]``); an action
    containing NaN raises ``ValueError``. Float64 actions are used as float64 (no rounding).

    * ``action_mode="direct"`` (default): the action is the whole command,

      ``f = f_min + (a[2] + 1) / 2 (f_max - f_min)``,
      ``h = a[0:2] / max(1, |a[0:2]|)``,
      ``T = f (sin(phi_max) h[0], sin(phi_max) h[1], sqrt(1 - sin^2(phi_max) |h|^2))``,

      a bijection from (unit disc) x [-1, 1] onto the set the paper's limits allow
      (``f_min <= |T| <= f_max`` = 2..40 N, tilt <= ``phi_max`` = 30 deg): ``h`` is the paper's
      ``v_12 / sin(phi_max)`` (eq 23). ``a = 0`` is 21 N straight up (hover needs 20.9 N plus the
      tether's pull). :meth:`thrust_to_action` inverts the map, :meth:`action_to_thrust` applies it.
    * ``action_mode="residual"``: ``T = T_paper(state) + residual_scale * a`` (N, per axis;
      ``residual_scale`` = 5 N by default), ``T_paper`` the paper's controller on the true state.
      ``a = 0`` is exactly the paper's controller. With ``residual_base="paper+I+FF"``,
      ``T = T_I+FF(obs) + residual_scale * a`` instead: ``T_I+FF`` is the paper's law with integral
      action and load-cell feed-forward (``tmav_gym.control.integral``, the ``paper+I+FF``
      baseline of ``tmav evaluate``) computed from the observation the env returned last (sensor
      noise included), its integrator and load-cell filter kept per env and restarted at every
      reset; ``a = 0`` is that baseline's episode, bit for bit. The observation stays the same
      (the integrator is not in it; the previous-action entries and the action-rate penalty are
      the residual's). With ``residual_base="paper+I+FF+DOB"`` the base also feeds forward a
      disturbance observer's estimate of the rest of the force on the vehicle (the frame's drag in
      the wind, from the change of the observed velocity and the command flown:
      ``tmav_gym.control.disturbance``): a zero action is ``tmav evaluate``'s ``paper+I+FF+DOB``.
      ``baseline_action()`` and ``BaselinePolicy`` give zeros in residual mode: the base,
      whichever it is.

    In both modes the final command is saturated with the paper's limits (f_min, f_max, phi_max;
    ``sim.advance``), so no policy gets more actuator than the baseline. ``info["thrust_vector"]``
    is the saturated command.

    With ``winch=True`` (a ground winch at the anchor, ``tmav_gym.physics.winch``) the action has a
    4th entry, the drum: in direct mode its speed command ``a[3] * speed_max`` (m/s, positive pays
    out; 2 m/s), in residual mode ``v_length + drum_residual_scale * a[3]`` on the length law
    ``v_length = d_dot + length_gain (|r| + slack_margin - L)`` (``tmav_gym.control.winch``) on the
    true state. With ``residual_base="paper+I+FF"`` and ``drum_base="tension"`` the drum's base is
    the tension law instead (PI on the observed drum load cell to 2 N with the distance-rate
    feed-forward, ``tmav_gym.control.winch.TensionController``, its integrator kept per env): a
    zero action is ``tmav evaluate``'s ``paper+I+FF+tension`` bit for bit. The drum's own loop
    limits its speed, acceleration and motor torque (``[winch]`` config table): a tension beyond
    the torque pays cable out whatever is commanded.

    ## Observation Space
    ``Box(-high, high, (24,), float32)`` by default (SI units, world frame ``S_R`` unless marked
    ``_B`` for the body frame). Values are clipped to the bounds; non-finite values read 0.

    | Num   | Observation                                                   | Bound (abs) | Unit  |
    | ----- | ------------------------------------------------------------- | ----------- | ----- |
    | 0-2   | position error ``r - r_d`` (x, y, z)                          | 2 max_distance (40) | m |
    | 3-5   | velocity ``r_dot`` (x, y, z)                                  | 50          | m/s   |
    | 6-8   | body X_B axis in the world (1st column of R, body -> world)   | 1           | -     |
    | 9-11  | body Y_B axis in the world (2nd column of R)                  | 1           | -     |
    | 12-14 | body Z_B axis in the world (3rd column of R; 14 is ``v_3``)   | 1           | -     |
    | 15-17 | angular velocity ``omega`` in S_B (gyro)                      | 50          | rad/s |
    | 18-20 | tether force on the vehicle in S_B (load cell; 0 when free)   | 1000        | N     |
    | 21-23 | previous action (the clipped action just applied; 0 at reset) | 1           | -     |
    | +4    | winch only: paid-out length, its rate, the drum's load cell, the previous drum action | length_max, 50, 1000, 1 | m, m/s, N, - |
    | 24-26 | wind velocity at the vehicle, world (only ``observe_wind``)   | 50          | m/s   |
    | last 3 | paper+I+FF's integral of the position error (only ``observe_integral``, after the wind if any) | 2 (its clamp) | m s |

    With ``attitude_obs="quaternion"`` entries 6-14 are replaced by the attitude quaternion
    (w, x, y, z), sign chosen so that w >= 0, and every later index moves down by 5 (19 entries,
    22 with wind). ``sensor_noise`` adds Gaussian noise (from ``np_random``, drawn for the whole
    episode at reset) to every entry but the previous action. ``env.obs_names`` lists the entries.

    ## Rewards
    Aligned with the paper's error measure (eq 26, ``E = sqrt((e_x^2 + e_y^2 + e_z^2) / 3)``,
    ``e = r - r_d``), per step::

        reward = reward_rms + reward_action_rate + reward_tilt + reward_termination
        reward_rms         = -E   (m; or -E^2 in m^2 with error_reward="squared")
        reward_action_rate = -action_rate_weight * |a_t - a_{t-1}|^2   (weight 0.1)
        reward_tilt        = -tilt_weight * tilt                   (rad, body Z from vertical; weight 0.1)
        reward_termination = -(remaining steps) * (max_distance / sqrt(3) + 12 action_rate_weight
                              + pi tilt_weight)   on termination only (``termination_penalty="auto"``)

    The automatic termination penalty is the most the remaining steps could have cost inside the
    region, so ending an episode early is never better than flying on. A number fixes it instead.
    The terms are in ``info`` (``reward_rms``, ``reward_action_rate``, ``reward_tilt``,
    ``reward_termination``).

    ## Starting State
    With ``target_range`` the episode's ``r_d`` is drawn first (``info["target"]``, ``env.target``;
    the observation's position error is relative to it), then the start around it.
    ``start="near_target"`` (default): the vehicle at ``r_d + U(-1, 1)^3 * start_position_noise``
    (0.5 m per axis) with velocity ``U(-1, 1)^3 * start_velocity_noise`` (0.5 m/s), level and at
    rest in rotation; a start beyond the tether's reach (``|r| > L``) is pulled radially onto
    ``|r| = L``. The tether is in its static equilibrium (still air) for that start, resting
    partly on the ground where it must (near r_d it mostly hangs straight down with its lower end
    on the ground; ``tmav_gym/physics/statics.py``), interior nodes at rest. Zero noise is allowed. ``start="takeoff"``: the paper's start, on the ground at the
    anchor, the tether coiled on the ground (no draws).

    ## Episode End
    ### Termination
    * crash: the vehicle is below ``floor_height`` (0.5 m) after having been above it
      (so a take-off is not a crash) - ``info["crashed"]``;
    * leaving the region ``|r - r_d| > max_distance`` (20 m) - ``info["out_of_bounds"]``;
    * a non-finite simulator state (or an arithmetic error inside the kernels): the state is
      rolled back to the last finite one and the episode ends - ``info["nonfinite"]``.
      ``step`` never raises for physics reasons.
    ### Truncation
    After ``episode_seconds`` (10 s = 500 steps at 0.02 s; ``env.spec.max_episode_steps``).
    ``info["episode_rms_error"]`` after every step: ``sqrt(mean over the episode's steps so far of
    |e|^2 / 3)`` (the states after each step), so the step that ends an episode carries the whole
    episode's, also when a wrapper (``TimeLimit``) cuts it.

    ## Info
    ``time`` (s, after the step), ``position`` (3,), ``velocity`` (3,), ``quaternion`` (4,, w x y
    z), ``angular_velocity`` (3,), ``target`` (3,), ``position_error`` (3,), ``rms_error`` (eq
    26 now), ``tilt`` (rad), ``tether_tension`` (N at the vehicle), ``anchor_tension`` (N),
    ``tether_force`` (3,, N world), ``tether_nodes`` ((n, 3) m, anchor first; (0, 3) in free
    flight), ``wind`` (3,, m/s at the vehicle), ``thrust_vector`` (3,, N, the saturated command;
    zeros at reset), ``crashed`` / ``out_of_bounds`` / ``nonfinite``; after a step also ``action``
    (the clipped action), the reward terms, and the episode so far: ``episode_rms_error`` (m),
    ``episode_return``, ``episode_length`` (steps); with a winch also ``paid_out_length`` (m),
    ``paid_out_rate`` (m/s), ``drum_command`` (m/s) and ``drum_tension`` (N, the winch's load cell:
    ``anchor_tension``). The batched envs give the same keys as
    (N, ...) arrays. These are the keys ``tmav_gym.replay.EpisodeBuffer`` reads.

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns an RGB frame (``height`` x ``width`` x 3,
    uint8) of the 3D scene: ground, anchor, target, the tether coloured by tension, the
    octocopter's arms oriented by its attitude, thrust and wind arrows
    (:mod:`tmav_gym.render`). ``render_mode="human"``: the same scene shown live, updated at every
    reset and step. ``metadata["render_fps"]`` is 1 / ``ctrl_dt``. With ``render_mode=None``
    (default) nothing is drawn or kept.

    ## Tasks
    Default episodes that score one thing each, registered free and tethered (the keywords are
    ``tmav_gym.TASKS``; keywords given to ``make`` override them). ``TetheredHover-v0``'s default
    episode mostly scores the recovery from the start offset (in free flight 0.062 of 0.062 m RMS;
    0.005 m from rest); the wind tasks start at rest at the target (zero start noise: level, still,
    the tether in its static equilibrium) and score the wind alone:

    | Task | Ids | Start | Target per episode | Wind |
    | ---- | --- | ----- | ------------------ | ---- |
    | wind rejection | `TetheredWindRejection-v0`, `FreeWindRejection-v0` | at rest at `r_d` | height U(8, 9) m, uniform over 4 m around the anchor's vertical (`target_range={"height": (8, 9), "radius": 4}`: at most 9.85 m from the anchor, so the 10 m tether hangs) | random sinusoid (the default's) + mean U(0, 5) m/s in a uniform horizontal direction + moderate Dryden turbulence |
    | turbulence | `TetheredTurbulence-v0`, `FreeTurbulence-v0` | at rest at `r_d` | as wind rejection | as wind rejection with severe Dryden turbulence and sinusoidal gusts up to 2 Hz (frequency U(0.2, 2) Hz) |
    | recovery | `TetheredRecovery-v0`, `FreeRecovery-v0` | the default offset (0.5 m, 0.5 m/s) | `(0, 0, 10)` | none |
    | winch take-off | `TetheredWinchTakeoff-v0` (``winch=True``) | on the ground at the anchor, 3 m paid out; 15 s | `(0, 0, 10)` | the default's |
    | winch reach | `TetheredWinchReach-v0` | at rest at `r_d`, paid out to the distance + 0.5 m | height U(12, 20) m, radius 8 m (beyond the fixed 10 m tether) | as wind rejection |
    | winch wind rejection | `TetheredWinchWindRejection-v0` | as wind rejection, paid out to the distance + 0.5 m | as wind rejection | as wind rejection (the same episodes per seed) |

    ## Arguments
    ``gymnasium.make("TetheredHover-v0", **kwargs)`` (or ``FreeHover-v0``, which sets
    ``tethered=False``). Values from a config file's ``[env]`` table come between these defaults
    and explicit keywords. An unknown keyword raises ``TypeError``; a bad value ``ValueError``
    (``ConfigError`` for simulator settings), naming it.

    | Parameter              | Default         | Description |
    | ---------------------- | --------------- | ----------- |
    | `config`               | `None`          | a `SimConfig`, a TOML path (simulator sections + optional `[env]` table of these keywords) or a dict; `None`: the paper's values |
    | `tethered`             | config (`True`) | `False`: free flight, no tether |
    | `n_nodes`              | config (`9`)    | tether nodes, anchor and vehicle included |
    | `attitude`             | config (`"geometric"`) | attitude loop: `"geometric"` (rotor torques) or `"ideal"` (body follows `v` at once), or a dict of `[attitude]` settings |
    | `integrator`           | config (`"fixed"`) | `"fixed"` (one ROS2 step per 2 ms) or `"accurate"` (64 sub-steps; accuracy in docs/model.md) |
    | `action_mode`          | `"direct"`      | `"direct"` or `"residual"` (see Action Space) |
    | `residual_scale`       | `5.0`           | N per unit action in residual mode |
    | `residual_base`        | `"paper"`       | what residual mode adds the action to: `"paper"` (the paper's law on the true state), `"paper+I+FF"` (paper+I+FF from the observation, integrator per env) or `"paper+I+FF+DOB"` (that with the disturbance observer; see Action Space); only with `action_mode="residual"` |
    | `target`               | `(0, 0, 10)`    | `r_d`, m |
    | `target_range`         | `None`          | `{"height": (low, high), "radius": r}` (m): a new `r_d` each episode, height uniform in the range, horizontal position uniform over the disc of radius `r` around the anchor; every point must be above `floor_height` and (tethered) within the tether's reach; `None`: always `target` (unused otherwise) |
    | `wind`                 | `"random"`      | `"random"` (amplitude U(0, 10) m/s, frequency U(0.2, 1) Hz, phase and direction U(0, 2 pi)), `"none"`, `"paper-3"`/`"paper-5"`/`"paper-7"`/`"paper-9"` (X axis, 0.5 Hz, phase 0), a number (paper case of that amplitude), a dict (`{"type": "random", "amplitude": (0, 5), "mean_speed": (0, 3)}`) or a spec object from `tmav_gym.envs.wind` |
    | `turbulence`           | `None`          | Dryden turbulence on top: `"light"`/`"moderate"`/`"severe"`, W20 in m/s, a dict of `DrydenWind` fields |
    | `ctrl_dt`              | `0.02`          | s, control step (a multiple of `sim.sim_dt` = 0.002 s) |
    | `episode_seconds`      | `10.0`          | s, time limit (truncation) |
    | `start`                | `"near_target"` | or `"takeoff"` (the paper's start on the ground) |
    | `start_position_noise` | `0.5`           | m, half-width of the uniform start offset per axis (number or 3 numbers) |
    | `start_velocity_noise` | `0.5`           | m/s, same for the start velocity |
    | `attitude_obs`         | `"matrix"`      | `"matrix"` (rotation-matrix columns) or `"quaternion"` |
    | `observe_wind`         | `False`         | append the wind velocity at the vehicle (an anemometer) |
    | `observe_integral`     | `False`         | append paper+I+FF's integrator state (the base's own memory, computed from earlier observations: no new sensor); only with `residual_base="paper+I+FF"` or `"paper+I+FF+DOB"` |
    | `sensor_noise`         | `None`          | `True` (defaults: `SENSOR_NOISE_DEFAULTS`), a factor on them, or a dict of per-sensor std (`position`, `velocity`, `attitude`, `angular_velocity`, `tether_force`, `wind`; others 0) |
    | `floor_height`         | `0.5`           | m, crash height |
    | `max_distance`         | `20.0`          | m, radius of the region around `r_d` |
    | `action_rate_weight`   | `0.1`           | weight of `reward_action_rate` |
    | `tilt_weight`          | `0.1`           | 1/rad, weight of `reward_tilt` |
    | `error_reward`         | `"rms"`         | `"rms"`: reward_rms = -E; `"squared"`: -E^2, whose episode sum is the episode RMS squared (times the steps) |
    | `termination_penalty`  | `"auto"`        | `"auto"` (see Rewards) or a fixed non-negative number |
    | `winch`                | `False`         | a ground winch: the drum as a 4th action, its readings observed (see Action Space) |
    | `drum_residual_scale`  | `1.0`           | m/s per unit drum action in residual mode |
    | `drum_base`            | `"length"`      | what residual mode adds the drum action to: `"length"` (the length law on the true state) or `"tension"` (the tension law on the observed load cell; only with `residual_base="paper+I+FF"` or `"paper+I+FF+DOB"`) |
    | `slack_margin`         | `0.5`           | m, the length law's cable beyond the vehicle's distance |
    | `length_gain`          | `2.0`           | 1/s, the length law's speed per metre of length error |
    | `start_length`         | `"auto"`        | m paid out at reset: `"auto"` = the start's distance + `slack_margin` (a take-off: `length_min`), or a number |
    | `render_mode`          | `None`          | `None`, `"rgb_array"` or `"human"` (see Rendering) |
    | `width`, `height`      | `480`, `480`    | pixels of a rendered frame |

    ``reset(seed=..., options=...)`` accepts the options ``wind``, ``turbulence`` and ``start``
    (same values as the keywords) for that episode only.

    Randomness comes only from ``self.np_random``; the same seed gives the same episode bit for
    bit. The env pickles (state included).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    DEFAULTS = DEFAULTS

    def __init__(self, config: Any = None, render_mode: str | None = None, *, width: int = 480, height: int = 480,
                 **kwargs: Any):
        self.render_mode = check_render_mode(render_mode)
        self._s = build_settings(config, **kwargs)
        s = self._s
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": render_fps(s.ctrl_dt)}
        self._render_size = (width, height)
        self._renderer = None
        self._last_info: dict[str, Any] | None = None  # kept only when rendering
        self.action_space = spaces.Box(-1.0, 1.0, shape=(s.act_dim,), dtype=np.float32)
        high32 = s.space_high.astype(np.float32)
        self.observation_space = spaces.Box(-high32, high32, dtype=np.float32)
        self._zeros3 = np.zeros(3)
        self._zeros_action = np.zeros(s.act_dim)
        self._tethered = bool(s.cfg.tethered)
        self._state: np.ndarray | None = None
        self._episode: Episode | None = None
        self._target = s.target.copy()  # the episode's r_d (drawn at reset with target_range)
        self._step = 0
        self._prev_action = np.zeros(s.act_dim)
        self._one_step = K.OneEnvStep(state_size(s.n, s.winch), s.n, s.obs_dim, s.winch)  # the compiled step
        self._armed = False
        self._err2_sum = 0.0
        self._return = 0.0
        # residual_base="paper+I+FF": its integrator and load-cell filter, and the observation it reads
        self._base = None
        if s.base_in_python:
            self._base = _residual.ResidualBase(s, 1)
        self._last_obs: np.ndarray | None = None

    # ---- public helpers ------------------------------------------------------------------

    @property
    def settings(self) -> Settings:
        """The resolved settings (config, arrays, layout)."""
        return self._s

    @property
    def config(self):
        """The ``SimConfig`` in use."""
        return self._s.cfg

    @property
    def obs_names(self) -> list[str]:
        return list(self._s.obs_names)

    @property
    def state(self) -> np.ndarray:
        """The true simulator state (float64, layout in ``tmav_gym.physics.params``); a copy."""
        if self._state is None:
            raise gym.error.ResetNeeded("TetheredHover: call reset() first")
        return self._state.copy()

    @property
    def target(self) -> np.ndarray:
        """This episode's ``r_d`` (m; before the first reset, the ``target`` keyword)."""
        return self._target.copy()

    @property
    def time(self) -> float:
        return self._step * self._s.ctrl_dt

    @property
    def ctrl_dt(self) -> float:
        return self._s.ctrl_dt

    @property
    def max_steps(self) -> int:
        return self._s.n_steps

    @property
    def wind_vector(self) -> np.ndarray:
        """This episode's wind vector (``W_*`` layout)."""
        return self._episode.wind.copy() if self._episode is not None else np.zeros(0)

    def action_to_thrust(self, action) -> np.ndarray:
        """The thrust-vector command (N, world, before saturation) an action gives now."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)[:3]
        if self._base is not None and self._last_obs is not None:
            import copy

            base = copy.deepcopy(self._base).thrust(self._last_obs[None])[0]  # a copy: asking advances no integrator
            return base + self._s.e[K.E_RESIDUAL_SCALE] * np.clip(a, -1.0, 1.0)
        state = self._state if self._state is not None else sim.initial_state(self._target, params=self._s.p, n_nodes=self._s.n)
        return K.prepare(a, state, self._target, self._s.c, self._s.e)[1]

    def thrust_to_action(self, thrust_vector) -> np.ndarray:
        """The direct-mode action (float64) that commands ``thrust_vector`` after saturation."""
        return K.direct_action(np.asarray(thrust_vector, dtype=np.float64).reshape(3), self._s.c)

    def baseline_action(self) -> np.ndarray:
        """The paper's controller on the true state, as this env's action (float64): the inverse
        direct map of its thrust vector (direct mode) or zeros (residual mode)."""
        if self._state is None:
            raise gym.error.ResetNeeded("TetheredHover: call reset() first")
        return K.baseline_action(self._state, self._target, self._s.c, self._s.e)

    # ---- Gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        s, _ = settings_for_options(self._s, options)
        ep = sample_episode(self.np_random, s)
        self._episode = ep
        self._target = ep.target
        self._state = ep.state
        self._step = 0
        self._prev_action = np.zeros(s.act_dim)
        self._armed = ep.armed
        self._err2_sum = 0.0
        self._return = 0.0
        obs, rec, nodes = K.observe(ep.state, ep.state, 0.0, s.p, s.c, ep.wind, ep.gusts, s.n, ep.target,
                                    self._zeros_action, self._zeros_action, self._zeros3, ep.noise[0], s.noise_std,
                                    s.obs_high, s.e, ep.armed, s.n_steps)
        rec[K.R_THRUST:K.R_THRUST + 3] = 0.0
        if self._base is not None:
            self._base.reset()
            self._last_obs = obs
            obs = _residual.with_integral(s, self._base, obs[None])[0]
        info = reset_info(self._tethered, rec, nodes, 0.0, ep.target, winch=s.winch)
        self._shown(info)
        return obs, info

    def step(self, action):
        if self._state is None:
            raise gym.error.ResetNeeded("TetheredHover: call reset() before step()")
        a = action
        s = self._s
        d = s.act_dim
        if type(a) is not np.ndarray or a.shape != (d,) or a.dtype != np.float64:  # one kernel signature
            a = np.asarray(action, dtype=np.float64)
            if a.shape != (d,):
                if a.size != d:
                    raise ValueError(f"TetheredHover: action must have {d} entries, got shape {a.shape}")
                a = a.reshape(d)
        ep = self._episode
        k = self._step
        k1 = k + 1
        noise = ep.noise[k1] if s.noise_on and k1 < ep.noise.shape[0] else ep.noise[0]
        remaining = s.n_steps - k1 if k1 < s.n_steps else 0
        e, prev = s.e, self._prev_action
        if self._base is not None:  # the kernels run the command base + residual in direct mode
            if np.isnan(a).any():
                raise ValueError(f"TetheredHover: action contains NaN: {action!r}")
            a_res, a_dir = _residual.direct_actions(s, self._base, self._last_obs[None], a[None],
                                                      self._target[None])
            a, e, prev = a_dir[0], s.e_direct, a_dir[0]  # prev = action: the kernel's action-rate term is 0
        # one compiled call: a block of one env through ``K.step_block``, exactly as ``K.step_batch``
        # runs each block (so env i of a batch is this env bit for bit)
        try:
            ok, new, a_clip, obs, rec, nodes = self._one_step(
                a, self._state, k * s.ctrl_dt, k1 * s.ctrl_dt, s.h, s.n_substeps, s.p, s.c, ep.wind, ep.gusts, s.n,
                s.integrator, s.accurate_substeps, ep.target, e, prev, noise, s.noise_std, s.obs_high,
                self._armed, remaining)
        except _PHYSICS_ERRORS:
            ok, obs, rec, nodes, new, a_clip = self._step_guarded(a, k, noise, remaining, e, prev)
        if not ok:
            raise ValueError(f"TetheredHover: action contains NaN: {action!r}")
        if self._base is not None:
            _residual.as_residual(s, obs[None], rec[None], a_res, self._prev_action[None])
            a_clip = a_res[0]
            self._last_obs = obs
            obs = _residual.with_integral(s, self._base, obs[None])[0]
        self._state = new
        self._prev_action = a_clip
        self._step = k1
        v = rec.tolist()
        self._armed = v[K.R_ARMED] != 0.0
        self._err2_sum += v[K.R_ERR2]
        reward = v[K.R_REWARD]
        self._return += reward
        terminated = v[K.R_TERMINATED] != 0.0
        truncated = k1 >= s.n_steps
        info = step_info(self._tethered, rec, nodes, k1 * s.ctrl_dt, ep.target, a_clip,
                         math.sqrt(self._err2_sum / k1), self._return, k1, winch=s.winch)
        self._shown(info)
        return obs, reward, terminated, truncated, info

    def _step_guarded(self, a, k, noise, remaining, e, prev_action):
        """The step in three calls, each guarded (an arithmetic error inside the kernels)."""
        s = self._s
        ep = self._episode
        prev = self._state
        if np.isnan(np.asarray(a, dtype=np.float64)).any():
            return False, None, None, None, prev, None
        a_clip, cmd = K.prepare(np.asarray(a, dtype=np.float64), prev, ep.target, s.c, e)
        drum = np.array([K.drum_command(a_clip, prev, s.n, e, s.p)]) if s.winch else None
        try:
            new = sim.advance(prev, cmd, k * s.ctrl_dt, s.h, s.n_substeps, s.p, s.c, ep.wind, ep.gusts, s.n,
                              s.integrator, s.accurate_substeps, drum)
        except _PHYSICS_ERRORS:
            new = np.full_like(prev, np.nan)
        args = (prev, (k + 1) * s.ctrl_dt, s.p, s.c, ep.wind, ep.gusts, s.n, ep.target, a_clip, prev_action, cmd,
                noise, s.noise_std, s.obs_high, e, self._armed, remaining)
        try:
            obs, rec, nodes = K.observe(new, *args)
        except _PHYSICS_ERRORS:
            new = np.full_like(prev, np.nan)
            obs, rec, nodes = K.observe(new, *args)
        if rec[K.R_NONFINITE] != 0.0:
            new = prev
        if drum is not None:
            rec[K.R_DRUM_CMD] = drum[0]
        return True, obs, rec, nodes, new, a_clip

    # ---- rendering ----------------------------------------------------------------------------

    def _shown(self, info: dict[str, Any]) -> None:
        if self.render_mode is not None:  # nothing is kept or drawn otherwise
            self._last_info = info
            if self.render_mode == "human":
                self.render()

    def render(self):
        """The current scene: an RGB array (``render_mode="rgb_array"``), or shown live (``"human"``,
        returns None). Without a render mode: a warning and None, as Gymnasium envs do."""
        if self.render_mode is None:
            gym.logger.warn("TetheredHover: render() without a render_mode; make the env with "
                            "render_mode='rgb_array' or 'human'")
            return None
        if self._last_info is None:
            raise gym.error.ResetNeeded("TetheredHover: call reset() before render()")
        if self._renderer is None:
            from ..render import make_renderer  # matplotlib / rerun only when rendering

            self._renderer = make_renderer(self.render_mode, self._s, *self._render_size)
        return self._renderer(self._last_info)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a figure or a viewer connection does not pickle; made again on demand
        return state

    def __repr__(self) -> str:
        s = self._s
        return (f"<TetheredHoverEnv tethered={s.cfg.tethered} n_nodes={s.n} action_mode={s.action_mode!r} "
                f"wind={s.wind_spec!r}>")
