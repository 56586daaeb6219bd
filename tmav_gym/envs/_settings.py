"""Keyword parsing and per-episode sampling shared by the single and the batched hover env.

:class:`EnvParams` declares the env keywords with the typed config layer's rules
(``tmav_gym.config``); :func:`build_settings` reads them once (an error names the keyword's path)
and packs everything the kernels need; :func:`sample_episode` draws one episode (wind, target, start, sensor
noise) from an env's ``np_random``, in a fixed order, so that a batch env and a single env given
the same seed draw the same numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import sim
from ..config import (
    ATTITUDE_MODES,
    INTEGRATORS,
    ConfigError,
    Rule,
    Section,
    SimConfig,
    build,
    check_keys,
    choice,
    custom,
    flag,
    from_dict,
    integer,
    known_keys,
    load_toml,
    number,
    span,
    table,
    vector,
)
from . import _kernels as K
from .wind import make_wind

# What ``action_mode="residual"`` adds the action to (``residual_base``).
RESIDUAL_BASES = ("paper", "paper+I+FF", "paper+I+FF+DOB")
# What residual mode adds a winch env's drum action to (``drum_base``): the length law (in the
# kernels, on the true state) or the tension law (outside them, on the observation).
DRUM_BASES = ("length", "tension")

# Default standard deviations of ``sensor_noise=True`` (per observation entry).
SENSOR_NOISE_DEFAULTS = {
    "position": 0.05,  # m, each component of r - r_d
    "velocity": 0.05,  # m/s
    "attitude": 0.005,  # -, each rotation-matrix entry / quaternion component
    "angular_velocity": 0.01,  # rad/s
    "tether_force": 0.1,  # N, each load-cell axis
    "wind": 0.2,  # m/s, anemometer (only with observe_wind)
}

# The most rows of a per-episode table (gust samples, sensor noise) an env draws at reset: 10^7
# rows are a few hundred MB per env and seconds per reset.
EPISODE_TABLE_ROWS_MAX = 1e7

MAX_DISTANCE_MAX = 1e4  # m, the largest region around the target

# Observation bounds (symmetric; values are clipped to them). float32-exact numbers.
OBS_VELOCITY_MAX = 50.0  # m/s
OBS_OMEGA_MAX = 50.0  # rad/s
OBS_FORCE_MAX = 1000.0  # N
OBS_WIND_MAX = 50.0  # m/s
INTEGRAL_MAX = 2.0  # m s, paper+I+FF's integrator clamp (IntegralFeedforwardController's integral_limit)


@dataclass(frozen=True)
class TargetRange(Section):
    """``target_range``: targets drawn per episode, the height uniform in (low, high) m and the
    horizontal point uniform over the disc of ``radius`` m around the anchor's vertical."""

    height: tuple[float, float] = span()  # m, (low, high); one number fixes it
    radius: float = number(ge=0.0)  # m


@dataclass(frozen=True)
class SensorNoise(Section):
    """``sensor_noise`` as a table: the standard deviation of each sensor's noise (0: none)."""

    position: float = number(0.0, ge=0.0)  # m
    velocity: float = number(0.0, ge=0.0)  # m/s
    attitude: float = number(0.0, ge=0.0)  # -
    angular_velocity: float = number(0.0, ge=0.0)  # rad/s
    tether_force: float = number(0.0, ge=0.0)  # N
    wind: float = number(0.0, ge=0.0)  # m/s


def _attitude_keyword(value: Any) -> dict | None:
    """``attitude``: None (the config's), a mode, or a table of ``[attitude]`` settings."""
    if value is None:
        return None
    if isinstance(value, str):
        return {"mode": Rule("choice", options=ATTITUDE_MODES).read(value)}
    if isinstance(value, dict):
        return dict(value)
    raise ConfigError(f"must be 'geometric', 'ideal' or a table of [attitude] settings, got {value!r}")


def _sensor_noise(value: Any) -> dict[str, float]:
    """``sensor_noise``: the per-sensor standard deviations (those a table leaves out are 0)."""
    if value is None or value is False:
        return {}
    if value is True:
        return dict(SENSOR_NOISE_DEFAULTS)
    if isinstance(value, dict):
        stds = dataclasses.asdict(build(SensorNoise, value))
        return {key: stds[key] for key in value}
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ConfigError(f"must be None, True, a number or a table of per-sensor std, got {value!r}")
    scale = Rule("number", ge=0.0).read(value)
    return {key: scale * std for key, std in SENSOR_NOISE_DEFAULTS.items()}


def _start_length(value: Any) -> str | float:
    """``start_length``: "auto" or a length > 0 (m)."""
    if isinstance(value, str):
        return Rule("choice", options=("auto",)).read(value)
    return Rule("number", gt=0.0).read(value)


def _termination_penalty(value: Any) -> str | float:
    """``termination_penalty``: "auto" or a number >= 0."""
    if isinstance(value, str):
        return Rule("choice", options=("auto",)).read(value)
    return Rule("number", ge=0.0).read(value)


@dataclass(frozen=True)
class EnvParams(Section):
    """The env keywords, read (see TetheredHoverEnv's docstring for what each means). The rules
    that need the simulator's config (the tether's reach, the physics step) are in
    :func:`build_settings`."""

    tethered: bool | None = flag(None, optional=True)  # None: from the config (True by default)
    n_nodes: int | None = integer(None, ge=2, low_note="anchor and vehicle", optional=True)  # None: from the config (9)
    attitude: dict | None = custom(_attitude_keyword, default=None)  # None: from the config ("geometric")
    integrator: str | None = choice(None, INTEGRATORS, optional=True)  # None: from the config ("fixed")
    action_mode: str = choice("direct", ("direct", "residual"))
    residual_scale: float = number(5.0, ge=0.0)  # N per unit action
    residual_base: str = choice("paper", RESIDUAL_BASES)
    observe_integral: bool = flag(False)
    target: tuple[float, float, float] = vector((0.0, 0.0, 10.0), scalar=True)  # m, r_d
    target_range: TargetRange | None = table(TargetRange, optional=True)  # None: every episode's target is ``target``
    wind: Any = "random"  # read with turbulence by make_wind, into wind_spec
    turbulence: Any = None
    ctrl_dt: float = number(0.02, gt=0.0)  # s
    episode_seconds: float = number(10.0, gt=0.0)  # s
    start: str = choice("near_target", ("near_target", "takeoff"))
    start_position_noise: tuple[float, float, float] = vector(0.5, scalar=True, ge=0.0)  # m, per axis
    start_velocity_noise: tuple[float, float, float] = vector(0.5, scalar=True, ge=0.0)  # m/s, per axis
    attitude_obs: str = choice("matrix", ("matrix", "quaternion"))
    observe_wind: bool = flag(False)
    sensor_noise: dict[str, float] = custom(_sensor_noise, default=None)  # per-sensor std after reading
    floor_height: float = number(0.5)  # m
    max_distance: float = number(20.0, gt=0.0, le=MAX_DISTANCE_MAX, unit=" m",
                                 high_note="the observation's bounds, 2 max_distance, are float32")
    action_rate_weight: float = number(0.1, ge=0.0)
    tilt_weight: float = number(0.1, ge=0.0)
    error_reward: str = choice("rms", ("rms", "squared"))
    termination_penalty: str | float = custom(_termination_penalty, default="auto")
    winch: bool = flag(False)  # a ground winch: a 4th action (the drum), 4 more observations
    drum_residual_scale: float = number(1.0, ge=0.0)  # m/s per unit drum action, residual mode
    drum_base: str = choice("length", DRUM_BASES)  # what residual mode adds the drum action to
    slack_margin: float = number(0.5)  # m, the length law's cable beyond the vehicle's distance
    length_gain: float = number(2.0, gt=0.0)  # 1/s, the length law's speed per metre of length error
    start_length: str | float = custom(_start_length, default="auto")  # m, paid out at reset
    wind_spec: Any = dataclasses.field(init=False, default=None)  # from wind and turbulence

    def check(self) -> None:
        object.__setattr__(self, "wind_spec", make_wind(self.wind, self.turbulence))
        if self.residual_base != "paper" and self.action_mode != "residual":
            raise ConfigError(f"{self.residual_base!r} is the base of action_mode='residual'; the env has "
                              f"action_mode={self.action_mode!r}", "residual_base")
        if self.observe_integral and not self.residual_base.startswith("paper+I+FF"):
            raise ConfigError("True observes paper+I+FF's integrator: it needs action_mode='residual' and "
                              "residual_base='paper+I+FF' or 'paper+I+FF+DOB', the env has "
                              f"{self.action_mode!r} / {self.residual_base!r}",
                              "observe_integral")
        if self.drum_base != "length" and not (self.winch and self.action_mode == "residual"
                                               and self.residual_base.startswith("paper+I+FF")):
            raise ConfigError(f"{self.drum_base!r} is a base of the drum's residual next to paper+I+FF's: it needs "
                              "winch=True, action_mode='residual' and residual_base='paper+I+FF' (or '+DOB'), the env has "
                              f"winch={self.winch!r}, {self.action_mode!r} / {self.residual_base!r}", "drum_base")
        floor = self.floor_height
        if self.target[2] <= floor:
            raise ConfigError(f"must be above floor_height = {floor} m (a hover there is a crash), got {self.target!r}",
                              "target")
        if self.target_range is not None and self.target_range.height[0] <= floor:
            raise ConfigError(f"must be above floor_height = {floor} m (a hover there is a crash), "
                              f"got {self.target_range.height!r}", "target_range.height")


# Defaults of every env keyword (see TetheredHoverEnv's docstring for what each means).
DEFAULTS: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(EnvParams) if f.init}
@dataclass
class Settings:
    """Everything resolved from the keywords (one object, shared by all envs of a batch)."""

    kwargs: dict[str, Any]  # the resolved keyword values
    cfg: SimConfig
    p: np.ndarray
    c: np.ndarray
    n: int
    h: float
    n_substeps: int
    integrator: int
    accurate_substeps: int  # ROS2 steps per physics step of the accurate integrator
    ctrl_dt: float
    n_steps: int
    target: np.ndarray
    target_range: tuple[float, float, float] | None  # (height low, height high, radius), m
    wind_spec: Any
    action_mode: str
    residual_base: str  # "paper" | "paper+I+FF" | "paper+I+FF+DOB" (residual mode)
    winch: bool  # a ground winch (the action's 4th entry)
    drum_base: str  # "length" | "tension" (residual mode with a winch)
    start_length: str | float  # "auto" (the start's distance + slack_margin) or m
    start: str
    start_position_noise: np.ndarray
    start_velocity_noise: np.ndarray
    e: np.ndarray
    obs_high: np.ndarray
    noise_std: np.ndarray
    noise_on: bool
    obs_names: list[str] = field(default_factory=list)
    # bounds of the entries appended outside the kernels (observe_integral), after obs_high's
    extra_high: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def space_high(self) -> np.ndarray:
        """Bounds of the whole observation (the kernels' entries, then the appended ones)."""
        return np.concatenate([self.obs_high, self.extra_high])

    @property
    def base_in_python(self) -> bool:
        """True when the residual's base is computed outside the kernels (paper+I+FF from the
        observation), which then run in direct mode on ``e_direct``."""
        return self.action_mode == "residual" and self.residual_base != "paper"

    @property
    def act_dim(self) -> int:
        """Action entries: the thrust vector's 3, and the drum's with a winch."""
        return 4 if self.winch else 3

    @property
    def reach(self) -> float | None:
        """m, the farthest a tethered vehicle can be from the anchor: the tether's length, or with a
        winch its longest paid-out length; None in free flight."""
        if not self.cfg.tethered:
            return None
        return self.cfg.winch.length_max if self.winch else self.cfg.tether.length

    @property
    def action_obs_index(self) -> int:
        return self.obs_names.index("previous action 0")

    @functools.cached_property
    def e_direct(self) -> np.ndarray:
        e = self.e.copy()
        e[K.E_MODE] = K.MODE_DIRECT
        if self.drum_base == "tension":  # the drum's command too comes from outside, as a direct action
            e[K.E_DRUM_MODE] = K.MODE_DIRECT
            e[K.E_DRUM_SCALE] = self.cfg.winch.speed_max
        return e

    @property
    def obs_dim(self) -> int:
        """Entries the kernels write (the observation without the appended ones)."""
        return int(self.obs_high.shape[0])

    @property
    def episode_seconds(self) -> float:
        return self.n_steps * self.ctrl_dt



def _f32(x: float) -> float:
    """x rounded to float32 and back, so float64 clipping at it never exceeds the float32 bound."""
    return float(np.float32(x))


def load_env_config(path: str | Path) -> tuple[SimConfig, dict[str, Any]]:
    """A TOML file: the simulator's sections (``[vehicle]``, ``[tether]``, ...) plus an optional
    ``[env]`` table of env keywords (their values are read by :func:`build_settings`, with the
    keywords given beside the file). Returns (SimConfig, env keywords)."""
    data = load_toml(path)
    try:
        return _split_env(data)
    except ConfigError as exc:
        raise exc.in_file(path) from None


def _split_env(data: dict) -> tuple[SimConfig, dict[str, Any]]:
    """The simulator's sections of ``data`` read, and its ``env`` table (keys checked)."""
    data = dict(data)
    env = data.pop("env", {})
    if not isinstance(env, dict):
        raise ConfigError(f"must be a table, got {env!r}", "env")
    try:
        check_keys(env, known_keys(EnvParams))
    except ConfigError as exc:
        raise exc.within("env") from None
    return from_dict(data), dict(env)


def _resolve_config(config: Any) -> tuple[SimConfig, dict[str, Any], Any]:
    """(SimConfig, the config's env keywords, how an error in one of those keywords is named)."""
    if config is None:
        return SimConfig(), {}, None
    if isinstance(config, SimConfig):
        return config, {}, None
    if isinstance(config, (str, Path)):
        cfg, env = load_env_config(config)
        return cfg, env, lambda exc: exc.within("env").in_file(config)
    if isinstance(config, dict):
        try:
            cfg, env = _split_env(config)
        except ConfigError as exc:
            raise exc.within("config") from None
        return cfg, env, lambda exc: exc.within("env").within("config")
    raise ConfigError(f"must be None, a SimConfig, a TOML path or a dict, got {config!r}", "config")


def build_settings(config: Any = None, **kwargs: Any) -> Settings:
    """Read the keywords (explicit > the config's ``env`` table > DEFAULTS). An unknown keyword is a
    TypeError; a bad value a ConfigError naming it (``ctrl_dt: ...``; from a file's ``[env]`` table
    ``FILE: env.ctrl_dt: ...``)."""
    for key in kwargs:
        if key not in DEFAULTS:
            raise TypeError(f"TetheredHover: unknown keyword {key!r}; known: config, {', '.join(sorted(DEFAULTS))}")
    cfg, file_env, name_file_error = _resolve_config(config)
    try:
        return _settings(cfg, {**file_env, **kwargs})
    except ConfigError as exc:
        key = exc.path.split(".")[0].split("[")[0]
        if name_file_error is not None and key in file_env and key not in kwargs:
            raise name_file_error(exc) from None
        raise


def _settings(cfg: SimConfig, keywords: dict[str, Any]) -> Settings:
    env = build(EnvParams, keywords)

    # ---- simulator overrides
    if env.tethered is not None:
        cfg = cfg.replace(tethered=env.tethered)
    if env.n_nodes is not None:
        cfg = cfg.replace(tether={"n_nodes": env.n_nodes})
    if env.attitude is not None:
        cfg = cfg.replace(attitude=env.attitude)
    if env.integrator is not None:
        cfg = cfg.replace(sim={"integrator": env.integrator})
    if env.winch:
        if not cfg.tethered:
            raise ConfigError("a winch needs the tether (tethered=True)", "winch")
        cfg = cfg.replace(winch={"enabled": True})
    elif cfg.winch.enabled:
        raise ConfigError("the config enables a winch: make the env with winch=True (its action has a drum entry)",
                          "winch")

    h = cfg.sim.sim_dt
    if cfg.tethered and cfg.sim.integrator == "fixed":
        # the limit was measured at the 2 ms step (sim.MAX_NODES_FIXED); a longer step lowers it in proportion
        max_nodes = sim.MAX_NODES_FIXED if h <= 0.002 else int(sim.MAX_NODES_FIXED * 0.002 / h)
        if cfg.n_nodes > max_nodes:
            raise ConfigError(f"{cfg.n_nodes} is more than the fixed integrator is stable at ({max_nodes} nodes at "
                              f"sim_dt = {h} s: shorter elements whip and snap within a step); use "
                              f"integrator='accurate' (64 sub-steps, stable at 257 nodes) or fewer nodes", "n_nodes")
    n_sub = int(round(env.ctrl_dt / h))
    if n_sub < 1 or abs(n_sub * h - env.ctrl_dt) > 1e-9 * env.ctrl_dt:
        raise ConfigError(f"must be a positive multiple of the physics step sim.sim_dt = {h} s, got {env.ctrl_dt!r}",
                          "ctrl_dt")
    ctrl_dt = n_sub * h
    ep = env.episode_seconds
    n_steps = int(round(ep / ctrl_dt))
    if n_steps < 1 or abs(n_steps * ctrl_dt - ep) > 1e-6 * ep:
        raise ConfigError(f"must be a positive multiple of ctrl_dt = {ctrl_dt} s, got {ep!r}", "episode_seconds")

    # m, the farthest a tethered target may be (with a winch: its longest paid-out length)
    reach = (cfg.winch.length_max if env.winch else cfg.tether.length) if cfg.tethered else None
    reach_name = "winch.length_max" if env.winch else "tether.length"
    target = np.array(env.target)
    if reach is not None and float(np.linalg.norm(target)) > reach:
        raise ConfigError(f"is {np.linalg.norm(target):.3f} m from the anchor, beyond the tether's reach "
                          f"({reach_name} = {reach} m), got {env.target!r}", "target")
    target_range = None
    if env.target_range is not None:
        (lo, hi), radius = env.target_range.height, env.target_range.radius
        if reach is not None and math.hypot(hi, radius) > reach:
            raise ConfigError(f"reaches {math.hypot(hi, radius):.3f} m from the anchor (height {hi}, radius {radius}), "
                              f"beyond the tether's reach ({reach_name} = {reach} m)", "target_range")
        target_range = (lo, hi, radius)
    # per-env tables drawn at every reset: gust samples and the sensor-noise table
    gust_dt = getattr(env.wind_spec, "dt", None)
    table_rows = max((ep + 1.0) / gust_dt if gust_dt else 0.0, n_steps + 1.0)
    if table_rows > EPISODE_TABLE_ROWS_MAX:
        raise ConfigError(f"{ep} s needs {table_rows:.3g} rows of per-episode tables (gust samples or sensor "
                          f"noise), more than {EPISODE_TABLE_ROWS_MAX:g}: shorten the episode", "episode_seconds")
    w_rate, w_tilt, max_dist = env.action_rate_weight, env.tilt_weight, env.max_distance
    err_max = max_dist / math.sqrt(3.0)  # m, the largest eq 26 error inside the region
    if env.termination_penalty == "auto":
        # the most a step can cost inside the region: |e| <= max_distance, |da|^2 <= 12, tilt <= pi
        err_cost = err_max * err_max if env.error_reward == "squared" else err_max
        term_const, term_per_step = 0.0, err_cost + 12.0 * w_rate + math.pi * w_tilt
    else:
        term_const, term_per_step = env.termination_penalty, 0.0

    # ---- observation layout
    names: list[str] = []
    high: list[float] = []
    groups: list[str] = []

    def add(group: str, labels: list[str], bound: float) -> None:
        names.extend(labels)
        high.extend([_f32(bound)] * len(labels))
        groups.extend([group] * len(labels))

    add("position", [f"position error {a} (m)" for a in "xyz"], 2.0 * max_dist)
    add("velocity", [f"velocity {a} (m/s)" for a in "xyz"], OBS_VELOCITY_MAX)
    if env.attitude_obs == "matrix":
        add("attitude", [f"R[{r},{col}] (body {'XYZ'[col]}_B axis, world {'xyz'[r]})" for col in range(3) for r in range(3)], 1.0)
    else:
        add("attitude", [f"quaternion {a}" for a in "wxyz"], 1.0)
    add("angular_velocity", [f"angular velocity {a}_B (rad/s)" for a in "xyz"], OBS_OMEGA_MAX)
    add("tether_force", [f"load cell force {a}_B (N)" for a in "xyz"], OBS_FORCE_MAX)
    add("action", [f"previous action {k}" for k in range(3)], 1.0)
    if env.winch:
        add("winch", ["paid-out length (m)"], cfg.winch.length_max)
        add("winch", ["pay-out rate (m/s)"], OBS_VELOCITY_MAX)
        add("winch", ["drum load cell (N)"], OBS_FORCE_MAX)
        add("winch", ["previous drum action"], 1.0)
    if env.observe_wind:
        add("wind", [f"wind velocity {a} (m/s)" for a in "xyz"], OBS_WIND_MAX)
    n_kernel = len(names)
    if env.observe_integral:  # appended by the env, after the kernels' entries
        add("integral", [f"paper+I+FF integral of position error {a} (m s)" for a in "xyz"], INTEGRAL_MAX)
    extra_high = np.array(high[n_kernel:])
    del high[n_kernel:], groups[n_kernel:]

    noise_std = np.array([env.sensor_noise.get(g, 0.0) for g in groups])
    noise_on = bool(np.any(noise_std > 0.0))

    e = np.zeros(K.N_E)
    e[K.E_MODE] = K.MODE_RESIDUAL if env.action_mode == "residual" else K.MODE_DIRECT
    e[K.E_RESIDUAL_SCALE] = env.residual_scale
    e[K.E_FLOOR] = env.floor_height
    e[K.E_MAX_DISTANCE] = max_dist
    e[K.E_W_RATE] = w_rate
    e[K.E_W_TILT] = w_tilt
    e[K.E_TERM_CONST] = term_const
    e[K.E_TERM_PER_STEP] = term_per_step
    e[K.E_ATT_MATRIX] = 1.0 if env.attitude_obs == "matrix" else 0.0
    e[K.E_OBS_WIND] = 1.0 if env.observe_wind else 0.0
    e[K.E_NOISE] = 1.0 if noise_on else 0.0
    e[K.E_ERR_SQUARED] = 1.0 if env.error_reward == "squared" else 0.0
    e[K.E_WINCH] = 1.0 if env.winch else 0.0
    e[K.E_DRUM_MODE] = K.MODE_RESIDUAL if env.action_mode == "residual" else K.MODE_DIRECT
    e[K.E_DRUM_SCALE] = env.drum_residual_scale if env.action_mode == "residual" else cfg.winch.speed_max
    e[K.E_SLACK_MARGIN] = env.slack_margin
    e[K.E_LENGTH_GAIN] = env.length_gain
    if env.winch and env.start_length != "auto":
        w = cfg.winch
        if not w.length_min <= env.start_length <= w.length_max:
            raise ConfigError(f"must be within the winch's [{w.length_min}, {w.length_max}] m, got "
                              f"{env.start_length!r}", "start_length")

    resolved = {**DEFAULTS, **keywords, "config": cfg}
    return Settings(
        kwargs=resolved,
        cfg=cfg,
        p=cfg.params_array(),
        c=cfg.controller_array(),
        n=cfg.n_nodes,
        h=h,
        n_substeps=n_sub,
        integrator=sim.INTEGRATOR_ACCURATE if cfg.sim.integrator == "accurate" else sim.INTEGRATOR_FIXED,
        accurate_substeps=cfg.sim.substeps,
        ctrl_dt=ctrl_dt,
        n_steps=n_steps,
        target=target,
        target_range=target_range,
        wind_spec=env.wind_spec,
        action_mode=env.action_mode,
        residual_base=env.residual_base,
        winch=env.winch,
        drum_base=env.drum_base,
        start_length=env.start_length,
        start=env.start,
        start_position_noise=np.array(env.start_position_noise),
        start_velocity_noise=np.array(env.start_velocity_noise),
        e=e,
        obs_high=np.array(high),
        noise_std=noise_std,
        noise_on=noise_on,
        obs_names=names,
        extra_high=extra_high,
    )


@dataclass
class Episode:
    target: np.ndarray  # r_d, m
    state: np.ndarray
    wind: np.ndarray
    gusts: np.ndarray
    noise: np.ndarray  # (n_steps + 1, d) float32 unit normals, or (1, d) zeros without noise
    armed: bool


def sample_target(rng: np.random.Generator, s: Settings) -> np.ndarray:
    """The episode's target: ``s.target``, or with ``target_range`` 3 uniform draws: the height, then
    a point uniform over the disc of ``radius`` around the anchor's vertical (distance, direction)."""
    if s.target_range is None:
        return s.target.copy()
    lo, hi, radius = s.target_range
    u = rng.uniform(size=3)
    rho = radius * math.sqrt(u[1])  # uniform over the disc's area
    psi = 2.0 * math.pi * u[2]
    return np.array([rho * math.cos(psi), rho * math.sin(psi), lo + (hi - lo) * u[0]])


def start_position(s: Settings, target: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Start position from unit-box draws u (3,): target + noise * u, then kept within the tether's
    reach (|r| <= L, radially) so the tether starts in a static equilibrium that is not stretched
    beyond its own weight, and above the ground."""
    pos = target + s.start_position_noise * u
    if s.cfg.tethered:
        # with a winch, within the paid-out length when it is given, else within the longest
        L = float(s.start_length) if (s.winch and s.start_length != "auto") else s.reach
        chord = float(np.sqrt(pos @ pos))
        if chord > L:
            pos = pos * (L / chord)
    pos[2] = max(pos[2], 0.0)
    return pos


def start_length(s: Settings, pos: np.ndarray) -> float | None:
    """With a winch, the paid-out length at reset: ``start_length``, or "auto": the start's distance
    from the anchor plus ``slack_margin`` (the length law's goal; a take-off starts at the shortest),
    within [length_min, length_max]. None without a winch."""
    if not s.winch:
        return None
    w = s.cfg.winch
    if s.start_length != "auto":
        return float(s.start_length)
    if s.start == "takeoff":
        return w.length_min
    return float(np.clip(np.linalg.norm(pos) + s.e[K.E_SLACK_MARGIN], w.length_min, w.length_max))


def sample_episode(rng: np.random.Generator, s: Settings) -> Episode:
    """One episode's randomness, in this order: the wind (``wind_spec.sample``), the target (3
    uniform draws, only with ``target_range``), 6 uniform draws for the start position/velocity
    offsets (near_target only), the sensor-noise table (only with noise). The same seed gives the
    same episode in the single and in the batched env."""
    wind, gusts = s.wind_spec.sample(rng, s.episode_seconds)
    wind = np.ascontiguousarray(wind, dtype=np.float64)
    gusts = np.ascontiguousarray(gusts, dtype=np.float64).reshape(-1, 3)
    target = sample_target(rng, s)
    if s.start == "takeoff":
        pos = np.zeros(3)
        vel = np.zeros(3)
    else:
        u = rng.uniform(-1.0, 1.0, size=6)
        pos = start_position(s, target, u[:3])
        vel = s.start_velocity_noise * u[3:]
    state = sim.initial_state(pos, vel, params=s.p, n_nodes=s.n, length=start_length(s, pos))
    if s.noise_on:
        noise = rng.standard_normal((s.n_steps + 1, s.obs_dim), dtype=np.float32)
    else:
        noise = np.zeros((1, s.obs_dim), dtype=np.float32)
    armed = bool(pos[2] >= s.e[K.E_FLOOR])
    return Episode(target=target, state=state, wind=wind, gusts=gusts, noise=noise, armed=armed)
