"""Wind specifications for the hover envs: small objects with one method, ``sample``.

``spec.sample(rng, duration=10.0)`` draws one episode's wind from ``rng`` (the env's
``np_random``; ``duration`` in s is how long a gust series must last) and returns
``(wind, gusts)``: the wind vector laid out as in :mod:`tmav_gym.physics.params` (``W_*``: mean
xyz, one sinusoid's amplitude / frequency / phase / horizontal direction, gust spacing) and an
``(m, 3)`` gust series in m/s (``(0, 3)`` for none). The simulator applies the wind, uniform in
space, to the frame and to every tether element.

Specs (all frozen dataclasses, picklable):

* :class:`NoWind` - still air.
* :class:`SinusoidWind` - one fixed sinusoid plus a fixed mean; :func:`paper_wind` gives the
  paper's cases (along X_R, 0.5 Hz, phase 0, amplitude 3 / 5 / 7 / 9 m/s).
* :class:`RandomSinusoidWind` - the env's default: amplitude, frequency, phase and direction drawn
  uniformly from ranges each episode, plus an optional random horizontal mean wind.
* :class:`DrydenWind` - any of the above plus Dryden turbulence (``physics/dryden.py``) drawn from
  the same ``rng``.

:func:`make_wind` turns the env's ``wind=`` / ``turbulence=`` keywords into a spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..physics.dryden import dryden_gusts
from ..physics.params import (
    N_WIND,
    W_AMPLITUDE,
    W_DIR_X,
    W_DIR_Y,
    W_FREQUENCY,
    W_GUST_DT,
    W_MEAN_X,
    W_MEAN_Y,
    W_MEAN_Z,
    W_PHASE,
)

__all__ = [
    "PAPER_AMPLITUDES",
    "TURBULENCE_LEVELS",
    "DrydenWind",
    "NoWind",
    "RandomSinusoidWind",
    "SinusoidWind",
    "WindSpec",
    "make_wind",
    "paper_wind",
]

PAPER_AMPLITUDES = (3.0, 5.0, 7.0, 9.0)  # m/s, Section 4
PAPER_FREQUENCY = 0.5  # Hz, Section 4

# MIL-HDBK-1797 wind speed at 20 ft for light / moderate / severe turbulence: 15 / 30 / 45 kt.
TURBULENCE_LEVELS = {"light": 7.716, "moderate": 15.433, "severe": 23.150}  # m/s

_NO_GUSTS = np.zeros((0, 3))

# The strongest wind accepted (m/s; hurricane force is 33 m/s, the anemometer reads up to 50) and the
# fastest sinusoid (Hz; ten physics steps of 2 ms per period). Beyond them no multirotor flies and
# the turbulence model's intensities overflow.
WIND_SPEED_MAX = 50.0
WIND_FREQUENCY_MAX = 50.0


@runtime_checkable
class WindSpec(Protocol):
    """Anything with ``sample(rng, duration) -> (wind (N_WIND,), gusts (m, 3))``."""

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]: ...


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _range(name: str, value: Any, *, low: float | None = None) -> tuple[float, float]:
    """A (lo, hi) pair with lo <= hi; a single number means (x, x)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo = hi = _finite(name, value)
    else:
        try:
            lo, hi = value
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number or a (low, high) pair, got {value!r}") from None
        lo, hi = _finite(name, lo), _finite(name, hi)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    if low is not None and lo < low:
        raise ValueError(f"{name} must be >= {low}, got {value!r}")
    return lo, hi


def _at_most(name: str, value: float, high: float, unit: str) -> None:
    if value > high:
        raise ValueError(f"{name} must be at most {high:g} {unit}, got {value!r}")


def _vector3(name: str, value: Any) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return tuple(float(x) for x in arr)


def _wind_vector(mean, amplitude, frequency, phase, direction) -> np.ndarray:
    w = np.zeros(N_WIND)
    w[W_MEAN_X], w[W_MEAN_Y], w[W_MEAN_Z] = mean
    w[W_AMPLITUDE] = amplitude
    w[W_FREQUENCY] = frequency
    w[W_PHASE] = phase
    w[W_DIR_X] = math.cos(direction)
    w[W_DIR_Y] = math.sin(direction)
    return w


@dataclass(frozen=True)
class NoWind:
    """Still air."""

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(N_WIND), _NO_GUSTS.copy()


@dataclass(frozen=True)
class SinusoidWind:
    """``mean + amplitude sin(2 pi frequency t + phase)`` along the horizontal ``direction``.

    amplitude m/s, frequency Hz, phase rad, direction rad from +X_R toward +Y_R, mean (3,) m/s.
    Draws nothing from ``rng``.
    """

    amplitude: float = 9.0
    frequency: float = PAPER_FREQUENCY
    phase: float = 0.0
    direction: float = 0.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if _finite("wind.amplitude", self.amplitude) < 0.0:
            raise ValueError(f"wind.amplitude must be >= 0, got {self.amplitude!r}")
        if _finite("wind.frequency", self.frequency) < 0.0:
            raise ValueError(f"wind.frequency must be >= 0, got {self.frequency!r}")
        _at_most("wind.amplitude", self.amplitude, WIND_SPEED_MAX, "m/s")
        _at_most("wind.frequency", self.frequency, WIND_FREQUENCY_MAX, "Hz")
        _finite("wind.phase", self.phase)
        _finite("wind.direction", self.direction)
        object.__setattr__(self, "mean", _vector3("wind.mean", self.mean))
        _at_most("|wind.mean|", float(np.linalg.norm(self.mean)), WIND_SPEED_MAX, "m/s")

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        return _wind_vector(self.mean, self.amplitude, self.frequency, self.phase, self.direction), _NO_GUSTS.copy()


def paper_wind(amplitude: float) -> SinusoidWind:
    """The paper's disturbance (Section 4): along X_R, 0.5 Hz, starting at phase 0, no mean."""
    return SinusoidWind(amplitude=float(amplitude), frequency=PAPER_FREQUENCY, phase=0.0, direction=0.0)


@dataclass(frozen=True)
class RandomSinusoidWind:
    """One sinusoid per episode with uniformly drawn parameters, plus an optional random mean.

    Each range is ``(low, high)`` (a single number fixes the value). Per episode, in this order:
    amplitude (m/s), frequency (Hz), phase (rad), direction (rad from +X_R toward +Y_R), mean speed
    (m/s, horizontal) and mean direction (rad). All six are always drawn, so the stream of draws
    does not depend on which ranges are degenerate. ``mean`` (3,) m/s is added on top.
    """

    amplitude: tuple[float, float] = (0.0, 10.0)
    frequency: tuple[float, float] = (0.2, 1.0)
    phase: tuple[float, float] = (0.0, 2.0 * math.pi)
    direction: tuple[float, float] = (0.0, 2.0 * math.pi)
    mean_speed: tuple[float, float] = (0.0, 0.0)
    mean_direction: tuple[float, float] = (0.0, 2.0 * math.pi)
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _range("wind.amplitude", self.amplitude, low=0.0))
        object.__setattr__(self, "frequency", _range("wind.frequency", self.frequency, low=0.0))
        object.__setattr__(self, "phase", _range("wind.phase", self.phase))
        object.__setattr__(self, "direction", _range("wind.direction", self.direction))
        object.__setattr__(self, "mean_speed", _range("wind.mean_speed", self.mean_speed, low=0.0))
        object.__setattr__(self, "mean_direction", _range("wind.mean_direction", self.mean_direction))
        object.__setattr__(self, "mean", _vector3("wind.mean", self.mean))
        _at_most("wind.amplitude", self.amplitude[1], WIND_SPEED_MAX, "m/s")
        _at_most("wind.frequency", self.frequency[1], WIND_FREQUENCY_MAX, "Hz")
        _at_most("wind.mean_speed + |wind.mean|", self.mean_speed[1] + float(np.linalg.norm(self.mean)),
                 WIND_SPEED_MAX, "m/s")

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        u = rng.uniform(size=6)
        amp, freq, phase, direc, ms, md = (
            lo + (hi - lo) * x
            for (lo, hi), x in zip(
                (self.amplitude, self.frequency, self.phase, self.direction, self.mean_speed, self.mean_direction), u
            )
        )
        mean = (self.mean[0] + ms * math.cos(md), self.mean[1] + ms * math.sin(md), self.mean[2])
        return _wind_vector(mean, amp, freq, phase, direc), _NO_GUSTS.copy()


GUST_DT_MIN = 1e-3  # s, the finest gust sample spacing accepted


@dataclass(frozen=True)
class DrydenWind:
    """``base`` plus Dryden turbulence (MIL-HDBK-1797 low altitude, ``physics/dryden.py``).

    wind_speed_20ft: W20 in m/s, sets the intensities (7.7 light, 15.4 moderate, 23.2 severe).
    altitude: m, sets the length scales (default 10 m, the paper's hover height).
    airspeed: m/s, the frozen-turbulence speed; ``None`` uses the base wind's RMS speed
        ``sqrt(|mean|^2 + amplitude^2 / 2)`` (floored at 0.5 m/s by ``dryden_gusts``).
    dt: s, spacing of the gust samples (linearly interpolated by the simulator).
    The gust axes follow the mean wind's horizontal direction, or the sinusoid's if there is no
    mean. The series covers the episode plus one second; the base is sampled first, then the
    turbulence (``5 * n_samples`` normals).
    """

    base: Any = field(default_factory=NoWind)
    wind_speed_20ft: float = TURBULENCE_LEVELS["light"]
    altitude: float = 10.0
    airspeed: float | None = None
    dt: float = 0.01

    def __post_init__(self) -> None:
        if not isinstance(self.base, WindSpec) or isinstance(self.base, type):
            raise ValueError(f"turbulence base must be a wind spec with .sample(rng, duration), got {self.base!r}")
        if _finite("turbulence.wind_speed_20ft", self.wind_speed_20ft) < 0.0:
            raise ValueError(f"turbulence.wind_speed_20ft must be >= 0, got {self.wind_speed_20ft!r}")
        _at_most("turbulence.wind_speed_20ft", self.wind_speed_20ft, WIND_SPEED_MAX, "m/s")
        if _finite("turbulence.altitude", self.altitude) <= 0.0:
            raise ValueError(f"turbulence.altitude must be > 0, got {self.altitude!r}")
        if self.airspeed is not None and _finite("turbulence.airspeed", self.airspeed) < 0.0:
            raise ValueError(f"turbulence.airspeed must be >= 0, got {self.airspeed!r}")
        if self.airspeed is not None:
            _at_most("turbulence.airspeed", self.airspeed, WIND_SPEED_MAX, "m/s")
        if _finite("turbulence.dt", self.dt) < GUST_DT_MIN:
            # the simulator steps at 2 ms and interpolates the gusts linearly: finer samples add
            # nothing but memory and reset time (1e-7 s asked for 10^8 samples per episode)
            raise ValueError(f"turbulence.dt must be >= {GUST_DT_MIN} s (the physics step is 0.002 s), got {self.dt!r}")

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        w, _ = self.base.sample(rng, duration)
        mean_h = math.hypot(w[W_MEAN_X], w[W_MEAN_Y])
        if self.airspeed is None:
            speed = math.sqrt(mean_h**2 + w[W_MEAN_Z] ** 2 + 0.5 * w[W_AMPLITUDE] ** 2)
        else:
            speed = float(self.airspeed)
        if mean_h > 1e-9:
            psi = math.atan2(w[W_MEAN_Y], w[W_MEAN_X])
        else:
            psi = math.atan2(w[W_DIR_Y], w[W_DIR_X])
        n = int(math.ceil((float(duration) + 1.0) / self.dt)) + 1
        gusts = dryden_gusts(rng, n, self.dt, speed, self.altitude, self.wind_speed_20ft, psi)
        w = w.copy()
        w[W_GUST_DT] = self.dt
        return w, gusts


_SPEC_TYPES = {
    "none": NoWind,
    "sinusoid": SinusoidWind,
    "random": RandomSinusoidWind,
}


def _from_dict(name: str, data: dict) -> Any:
    data = dict(data)
    kind = data.pop("type", None)
    if kind == "paper":
        if set(data) - {"amplitude"}:
            raise ValueError(f"{name}: a 'paper' wind takes only 'amplitude', got {sorted(data)}")
        return paper_wind(_finite(f"{name}.amplitude", data.get("amplitude", 9.0)))
    if kind not in _SPEC_TYPES:
        raise ValueError(f"{name}: 'type' must be one of {sorted(_SPEC_TYPES) + ['paper']}, got {kind!r}")
    cls = _SPEC_TYPES[kind]
    known = {f.name for f in fields(cls)}
    for key in data:
        if key not in known:
            raise ValueError(f"{name}: unknown key {key!r} for a {kind!r} wind; known: {sorted(known)}")
    return cls(**data)


def make_wind(wind: Any = "random", turbulence: Any = None) -> Any:
    """A wind spec from the env keywords.

    ``wind``: a spec object (anything with ``sample(rng, duration)``); ``None`` / ``"none"`` /
    ``"calm"``; ``"random"`` (:class:`RandomSinusoidWind` defaults); ``"paper-3"``, ``"paper-5"``,
    ``"paper-7"``, ``"paper-9"`` (or ``"paper-<A>"``, or a number A: :func:`paper_wind`); or a dict
    ``{"type": "none" | "sinusoid" | "random" | "paper", **fields}``.

    ``turbulence``: ``None`` (default, none); ``"light"`` / ``"moderate"`` / ``"severe"``; a number
    (W20, m/s); a dict of :class:`DrydenWind` fields (without ``base``); or a :class:`DrydenWind`
    (its own base is replaced by ``wind``).
    """
    if wind is None or (isinstance(wind, str) and wind.lower() in ("none", "calm")):
        spec: Any = NoWind()
    elif isinstance(wind, str):
        key = wind.lower()
        if key == "random":
            spec = RandomSinusoidWind()
        elif key.startswith("paper-"):
            try:
                amp = float(key[len("paper-"):])
            except ValueError:
                raise ValueError(f"wind: expected 'paper-<amplitude m/s>' such as 'paper-9', got {wind!r}") from None
            spec = paper_wind(_finite("wind amplitude", amp))
        else:
            raise ValueError(
                f"wind: unknown wind {wind!r}; use 'random', 'none', 'paper-3/5/7/9', a number, a dict or a wind spec"
            )
    elif isinstance(wind, (int, float)) and not isinstance(wind, bool):
        spec = paper_wind(_finite("wind", wind))
    elif isinstance(wind, dict):
        spec = _from_dict("wind", wind)
    elif isinstance(wind, WindSpec) and not isinstance(wind, type):
        spec = wind
    else:
        raise ValueError(f"wind: expected a string, number, dict or an object with sample(rng, duration), got {wind!r}")

    if turbulence is None or turbulence is False:
        return spec
    if isinstance(turbulence, DrydenWind):
        return DrydenWind(base=spec, wind_speed_20ft=turbulence.wind_speed_20ft, altitude=turbulence.altitude,
                          airspeed=turbulence.airspeed, dt=turbulence.dt)
    if isinstance(turbulence, str):
        if turbulence.lower() not in TURBULENCE_LEVELS:
            raise ValueError(f"turbulence: expected one of {sorted(TURBULENCE_LEVELS)}, got {turbulence!r}")
        return DrydenWind(base=spec, wind_speed_20ft=TURBULENCE_LEVELS[turbulence.lower()])
    if isinstance(turbulence, (int, float)) and not isinstance(turbulence, bool):
        return DrydenWind(base=spec, wind_speed_20ft=_finite("turbulence", turbulence))
    if isinstance(turbulence, dict):
        known = {f.name for f in fields(DrydenWind)} - {"base"}
        for key in turbulence:
            if key not in known:
                raise ValueError(f"turbulence: unknown key {key!r}; known: {sorted(known)}")
        return DrydenWind(base=spec, **turbulence)
    raise ValueError(f"turbulence: expected None, 'light', 'moderate', 'severe', a number, a dict or DrydenWind, got {turbulence!r}")
