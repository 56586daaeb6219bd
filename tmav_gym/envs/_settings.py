"""Keyword parsing and per-episode sampling shared by the single and the batched hover env.

:func:`build_settings` validates the env keywords once (an error names the keyword) and packs
everything the kernels need; :func:`sample_episode` draws one episode (wind, target, start, sensor
noise) from an env's ``np_random``, in a fixed order, so that a batch env and a single env given
the same seed draw the same numbers.
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import sim
from ..config import ConfigError, SimConfig, from_dict
from . import _kernels as K
from .wind import _range as wind_range
from .wind import make_wind

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# Defaults of every env keyword (see TetheredHoverEnv's docstring for what each means).
DEFAULTS: dict[str, Any] = {
    "tethered": None,  # None: from the config (True by default)
    "n_nodes": None,  # None: from the config (9)
    "attitude": None,  # None: from the config ("geometric")
    "integrator": None,  # None: from the config ("fixed")
    "action_mode": "direct",
    "residual_scale": 5.0,
    "residual_base": "paper",
    "observe_integral": False,
    "target": (0.0, 0.0, 10.0),
    "target_range": None,  # None: every episode's target is ``target``
    "wind": "random",
    "turbulence": None,
    "ctrl_dt": 0.02,
    "episode_seconds": 10.0,
    "start": "near_target",
    "start_position_noise": 0.5,
    "start_velocity_noise": 0.5,
    "attitude_obs": "matrix",
    "observe_wind": False,
    "sensor_noise": None,
    "floor_height": 0.5,
    "max_distance": 20.0,
    "action_rate_weight": 0.1,
    "tilt_weight": 0.1,
    "error_reward": "rms",
    "termination_penalty": "auto",
}

# What ``action_mode="residual"`` adds the action to (``residual_base``).
RESIDUAL_BASES = ("paper", "paper+I+FF")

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


def _err(key: str, msg: str) -> ValueError:
    return ValueError(f"TetheredHover: keyword {key!r} {msg}")


def _number(key: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _err(key, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise _err(key, f"must be finite, got {value!r}")
    if positive and not v > 0.0:
        raise _err(key, f"must be > 0, got {value!r}")
    if non_negative and v < 0.0:
        raise _err(key, f"must be >= 0, got {value!r}")
    return v


def _vec3(key: str, value: Any, *, non_negative: bool = False) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value, value)
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _err(key, f"must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise _err(key, f"must be 3 finite numbers, got {value!r}")
    if non_negative and np.any(arr < 0.0):
        raise _err(key, f"must be >= 0, got {value!r}")
    return arr


def _bool(key: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise _err(key, f"must be True or False, got {value!r}")
    return bool(value)


def _choice(key: str, value: Any, options: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in options:
        raise _err(key, f"must be one of {options}, got {value!r}")
    return value


def _target_range(value: Any, floor: float, reach: float | None) -> tuple[float, float, float] | None:
    """``target_range``: None, or ``{"height": (low, high), "radius": r}`` (m; a single number fixes
    the height). Every target it can draw must be above the floor and, tethered, within ``reach``."""
    key = "target_range"
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) != {"height", "radius"}:
        raise _err(key, f"must be None or a dict with keys 'height' ((low, high) m) and 'radius' (m), got {value!r}")
    height = value["height"]
    try:
        lo, hi = wind_range("'height'", height)  # a number, or a (low, high) pair with low <= high
    except ValueError as exc:
        raise _err(key, str(exc)) from None
    radius = _number(key, value["radius"], non_negative=True)
    if lo <= floor:
        raise _err(key, f"'height' must be above floor_height = {floor} m (a hover there is a crash), got {height!r}")
    if reach is not None and math.hypot(hi, radius) > reach:
        raise _err(key, f"reaches {math.hypot(hi, radius):.3f} m from the anchor (height {hi}, radius {radius}), "
                        f"beyond the tether's reach (tether.length = {reach} m), got {value!r}")
    return lo, hi, radius


def _f32(x: float) -> float:
    """x rounded to float32 and back, so float64 clipping at it never exceeds the float32 bound."""
    return float(np.float32(x))


def load_env_config(path: str | Path) -> tuple[SimConfig, dict[str, Any]]:
    """A TOML file: the simulator's sections (``[vehicle]``, ``[tether]``, ...) plus an optional
    ``[env]`` table of env keywords. Returns (SimConfig, env keywords)."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    env = data.pop("env", {})
    if not isinstance(env, dict):
        raise ConfigError(f"{path}: [env] must be a table")
    for key in env:
        if key not in DEFAULTS:
            raise ConfigError(f"{path}: unknown key 'env.{key}'; known: {', '.join(sorted(DEFAULTS))}")
    try:
        cfg = from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    return cfg, dict(env)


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
    residual_base: str  # "paper" | "paper+I+FF" (residual mode)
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
    def action_obs_index(self) -> int:
        return self.obs_names.index("previous action 0")

    @functools.cached_property
    def e_direct(self) -> np.ndarray:
        e = self.e.copy()
        e[K.E_MODE] = K.MODE_DIRECT
        return e

    @property
    def obs_dim(self) -> int:
        """Entries the kernels write (the observation without the appended ones)."""
        return int(self.obs_high.shape[0])

    @property
    def episode_seconds(self) -> float:
        return self.n_steps * self.ctrl_dt



def _resolve_config(config: Any) -> tuple[SimConfig, dict[str, Any]]:
    if config is None:
        return SimConfig(), {}
    if isinstance(config, SimConfig):
        return config, {}
    if isinstance(config, (str, Path)):
        return load_env_config(config)
    if isinstance(config, dict):
        data = dict(config)
        env = data.pop("env", {})
        for key in env:
            if key not in DEFAULTS:
                raise ConfigError(f"unknown key 'env.{key}'; known: {', '.join(sorted(DEFAULTS))}")
        return from_dict(data), dict(env)
    raise _err("config", f"must be None, a SimConfig, a TOML path or a dict, got {config!r}")


def build_settings(config: Any = None, **kwargs: Any) -> Settings:
    """Validate the keywords (explicit > the config file's ``[env]`` table > DEFAULTS)."""
    for key in kwargs:
        if key not in DEFAULTS:
            raise TypeError(f"TetheredHover: unknown keyword {key!r}; known: config, {', '.join(sorted(DEFAULTS))}")
    cfg, file_env = _resolve_config(config)
    kw = {**DEFAULTS, **file_env, **kwargs}

    # ---- simulator overrides
    if kw["tethered"] is not None:
        cfg = cfg.replace(tethered=_bool("tethered", kw["tethered"]))
    if kw["n_nodes"] is not None:
        nn = kw["n_nodes"]
        if isinstance(nn, bool) or not isinstance(nn, (int, np.integer)) or nn < 2:
            raise _err("n_nodes", f"must be an integer >= 2 (anchor and vehicle), got {nn!r}")
        cfg = cfg.replace(tether={"n_nodes": int(nn)})
    if kw["attitude"] is not None:
        att = kw["attitude"]
        if isinstance(att, str):
            cfg = cfg.replace(attitude={"mode": _choice("attitude", att, ("geometric", "ideal"))})
        elif isinstance(att, dict):
            cfg = cfg.replace(attitude=att)
        else:
            raise _err("attitude", f"must be 'geometric', 'ideal' or a dict of attitude settings, got {att!r}")
    if kw["integrator"] is not None:
        cfg = cfg.replace(sim={"integrator": _choice("integrator", kw["integrator"], ("fixed", "accurate"))})

    h = cfg.sim.sim_dt
    if cfg.tethered and cfg.sim.integrator == "fixed":
        # the limit was measured at the 2 ms step (sim.MAX_NODES_FIXED); a longer step lowers it in proportion
        max_nodes = sim.MAX_NODES_FIXED if h <= 0.002 else int(sim.MAX_NODES_FIXED * 0.002 / h)
        if cfg.n_nodes > max_nodes:
            raise _err("n_nodes", f"= {cfg.n_nodes} is more than the fixed integrator is stable at ({max_nodes} nodes at "
                                  f"sim_dt = {h} s: shorter elements whip and snap within a step); use "
                                  f"integrator='accurate' (64 sub-steps, stable at 257 nodes) or fewer nodes")
    ctrl_dt = _number("ctrl_dt", kw["ctrl_dt"], positive=True)
    n_sub = int(round(ctrl_dt / h))
    if n_sub < 1 or abs(n_sub * h - ctrl_dt) > 1e-9 * ctrl_dt:
        raise _err("ctrl_dt", f"must be a positive multiple of the physics step sim.sim_dt = {h} s, got {ctrl_dt!r}")
    ctrl_dt = n_sub * h
    ep = _number("episode_seconds", kw["episode_seconds"], positive=True)
    n_steps = int(round(ep / ctrl_dt))
    if n_steps < 1 or abs(n_steps * ctrl_dt - ep) > 1e-6 * ep:
        raise _err("episode_seconds", f"must be a positive multiple of ctrl_dt = {ctrl_dt} s, got {ep!r}")

    target = _vec3("target", kw["target"])
    mode = _choice("action_mode", kw["action_mode"], ("direct", "residual"))
    residual_scale = _number("residual_scale", kw["residual_scale"], non_negative=True)
    residual_base = _choice("residual_base", kw["residual_base"], RESIDUAL_BASES)
    if residual_base != "paper" and mode != "residual":
        raise _err("residual_base", f"= {residual_base!r} is the base of action_mode='residual'; the env has "
                                    f"action_mode={mode!r}")
    observe_integral = _bool("observe_integral", kw["observe_integral"])
    if observe_integral and residual_base != "paper+I+FF":
        raise _err("observe_integral", "= True observes paper+I+FF's integrator: it needs action_mode='residual' "
                                       f"and residual_base='paper+I+FF', the env has {mode!r} / {residual_base!r}")
    try:
        wind_spec = make_wind(kw["wind"], kw["turbulence"])
    except ValueError as exc:
        raise ValueError(f"TetheredHover: {exc}") from None
    start = _choice("start", kw["start"], ("near_target", "takeoff"))
    pos_noise = _vec3("start_position_noise", kw["start_position_noise"], non_negative=True)
    vel_noise = _vec3("start_velocity_noise", kw["start_velocity_noise"], non_negative=True)
    att_obs = _choice("attitude_obs", kw["attitude_obs"], ("matrix", "quaternion"))
    observe_wind = _bool("observe_wind", kw["observe_wind"])
    floor = _number("floor_height", kw["floor_height"])
    max_dist = _number("max_distance", kw["max_distance"], positive=True)
    if max_dist > MAX_DISTANCE_MAX:  # the observation's bounds (2 max_distance) are float32
        raise _err("max_distance", f"must be at most {MAX_DISTANCE_MAX:g} m, got {kw['max_distance']!r}")
    target_range = _target_range(kw["target_range"], floor, cfg.tether.length if cfg.tethered else None)
    if target[2] <= floor:
        raise _err("target", f"must be above floor_height = {floor} m (a hover there is a crash), got {kw['target']!r}")
    if cfg.tethered and float(np.linalg.norm(target)) > cfg.tether.length:
        raise _err("target", f"is {np.linalg.norm(target):.3f} m from the anchor, beyond the tether's reach "
                             f"(tether.length = {cfg.tether.length} m), got {kw['target']!r}")
    # per-env tables drawn at every reset: gust samples and the sensor-noise table
    gust_dt = getattr(wind_spec, "dt", None)
    table_rows = max((ep + 1.0) / gust_dt if gust_dt else 0.0, n_steps + 1.0)
    if table_rows > EPISODE_TABLE_ROWS_MAX:
        raise _err("episode_seconds", f"= {ep} s needs {table_rows:.3g} rows of per-episode tables (gust samples "
                                      f"or sensor noise), more than {EPISODE_TABLE_ROWS_MAX:g}: shorten the episode")
    w_rate = _number("action_rate_weight", kw["action_rate_weight"], non_negative=True)
    w_tilt = _number("tilt_weight", kw["tilt_weight"], non_negative=True)
    error_reward = _choice("error_reward", kw["error_reward"], ("rms", "squared"))
    err_max = max_dist / math.sqrt(3.0)  # m, the largest eq 26 error inside the region
    tp = kw["termination_penalty"]
    if isinstance(tp, str):
        _choice("termination_penalty", tp, ("auto",))
        # the most a step can cost inside the region: |e| <= max_distance, |da|^2 <= 12, tilt <= pi
        err_cost = err_max * err_max if error_reward == "squared" else err_max
        term_const, term_per_step = 0.0, err_cost + 12.0 * w_rate + math.pi * w_tilt
    else:
        term_const, term_per_step = _number("termination_penalty", tp, non_negative=True), 0.0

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
    if att_obs == "matrix":
        add("attitude", [f"R[{r},{col}] (body {'XYZ'[col]}_B axis, world {'xyz'[r]})" for col in range(3) for r in range(3)], 1.0)
    else:
        add("attitude", [f"quaternion {a}" for a in "wxyz"], 1.0)
    add("angular_velocity", [f"angular velocity {a}_B (rad/s)" for a in "xyz"], OBS_OMEGA_MAX)
    add("tether_force", [f"load cell force {a}_B (N)" for a in "xyz"], OBS_FORCE_MAX)
    add("action", [f"previous action {k}" for k in range(3)], 1.0)
    if observe_wind:
        add("wind", [f"wind velocity {a} (m/s)" for a in "xyz"], OBS_WIND_MAX)
    n_kernel = len(names)
    if observe_integral:  # appended by the env, after the kernels' entries
        add("integral", [f"paper+I+FF integral of position error {a} (m s)" for a in "xyz"], INTEGRAL_MAX)
    extra_high = np.array(high[n_kernel:])
    del high[n_kernel:], groups[n_kernel:]

    sn = kw["sensor_noise"]
    if sn is None or sn is False:
        stds = {}
    elif sn is True:
        stds = dict(SENSOR_NOISE_DEFAULTS)
    elif isinstance(sn, (int, float)) and not isinstance(sn, bool):
        scale = _number("sensor_noise", sn, non_negative=True)
        stds = {k: scale * v for k, v in SENSOR_NOISE_DEFAULTS.items()}
    elif isinstance(sn, dict):
        stds = {}
        for key, v in sn.items():
            if key not in SENSOR_NOISE_DEFAULTS:
                raise _err("sensor_noise", f"has unknown sensor {key!r}; known: {sorted(SENSOR_NOISE_DEFAULTS)}")
            stds[key] = _number(f"sensor_noise[{key!r}]", v, non_negative=True)
    else:
        raise _err("sensor_noise", f"must be None, True, a number or a dict of per-sensor std, got {sn!r}")
    noise_std = np.array([stds.get(g, 0.0) for g in groups])
    noise_on = bool(np.any(noise_std > 0.0))

    e = np.zeros(K.N_E)
    e[K.E_MODE] = K.MODE_RESIDUAL if mode == "residual" else K.MODE_DIRECT
    e[K.E_RESIDUAL_SCALE] = residual_scale
    e[K.E_FLOOR] = floor
    e[K.E_MAX_DISTANCE] = max_dist
    e[K.E_W_RATE] = w_rate
    e[K.E_W_TILT] = w_tilt
    e[K.E_TERM_CONST] = term_const
    e[K.E_TERM_PER_STEP] = term_per_step
    e[K.E_ATT_MATRIX] = 1.0 if att_obs == "matrix" else 0.0
    e[K.E_OBS_WIND] = 1.0 if observe_wind else 0.0
    e[K.E_NOISE] = 1.0 if noise_on else 0.0
    e[K.E_ERR_SQUARED] = 1.0 if error_reward == "squared" else 0.0

    resolved = dict(kw)
    resolved["config"] = cfg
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
        wind_spec=wind_spec,
        action_mode=mode,
        residual_base=residual_base,
        start=start,
        start_position_noise=pos_noise,
        start_velocity_noise=vel_noise,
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
        L = s.cfg.tether.length
        chord = float(np.sqrt(pos @ pos))
        if chord > L:
            pos = pos * (L / chord)
    pos[2] = max(pos[2], 0.0)
    return pos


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
    state = sim.initial_state(pos, vel, params=s.p, n_nodes=s.n)
    if s.noise_on:
        noise = rng.standard_normal((s.n_steps + 1, s.obs_dim), dtype=np.float32)
    else:
        noise = np.zeros((1, s.obs_dim), dtype=np.float32)
    armed = bool(pos[2] >= s.e[K.E_FLOOR])
    return Episode(target=target, state=state, wind=wind, gusts=gusts, noise=noise, armed=armed)
