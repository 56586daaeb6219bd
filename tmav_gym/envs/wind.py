"""Wind specifications for the hover envs: small objects with one method, ``sample``.

``spec.sample(rng, duration=10.0)`` draws one episode's wind from ``rng`` (the env's
``np_random``; ``duration`` in s is how long a gust series must last) and returns
``(wind, gusts)``: the wind vector laid out as in :mod:`tmav_gym.physics.params` (``W_*``: mean
xyz, one sinusoid's amplitude / frequency / phase / horizontal direction, gust spacing) and an
``(m, 3)`` gust series in m/s (``(0, 3)`` for none). The simulator applies the wind, uniform in
space, to the frame and to every tether element.

Specs (all frozen dataclasses, picklable; their fields are read by the typed config layer,
``tmav_gym.config``, so a bad value names its path, e.g. ``wind.amplitude``):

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

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..config import ConfigError, Section, build, custom, number, span, vector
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


def _speed_at_most(key: str, speed: float, what: str) -> None:
    if speed > WIND_SPEED_MAX:
        raise ConfigError(f"{what} must be at most {WIND_SPEED_MAX:g} m/s, got {speed!r}", key)


def _wind_spec(spec: Any) -> Any:
    """``spec`` if it is a wind spec (an object with ``sample(rng, duration)``)."""
    if not isinstance(spec, WindSpec) or isinstance(spec, type):
        raise ConfigError(f"must be a wind spec with .sample(rng, duration), got {spec!r}")
    return spec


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
class NoWind(Section):
    """Still air."""

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(N_WIND), _NO_GUSTS.copy()


@dataclass(frozen=True)
class SinusoidWind(Section):
    """``mean + amplitude sin(2 pi frequency t + phase)`` along the horizontal ``direction``.

    amplitude m/s, frequency Hz, phase rad, direction rad from +X_R toward +Y_R, mean (3,) m/s.
    Draws nothing from ``rng``.
    """

    amplitude: float = number(9.0, ge=0.0, le=WIND_SPEED_MAX, unit=" m/s")
    frequency: float = number(PAPER_FREQUENCY, ge=0.0, le=WIND_FREQUENCY_MAX, unit=" Hz")
    phase: float = number(0.0)
    direction: float = number(0.0)
    mean: tuple[float, float, float] = vector((0.0, 0.0, 0.0))

    def check(self) -> None:
        _speed_at_most("mean", float(np.linalg.norm(self.mean)), "|mean|")

    def sample(self, rng: np.random.Generator, duration: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        return _wind_vector(self.mean, self.amplitude, self.frequency, self.phase, self.direction), _NO_GUSTS.copy()


def paper_wind(amplitude: float) -> SinusoidWind:
    """The paper's disturbance (Section 4): along X_R, 0.5 Hz, starting at phase 0, no mean."""
    return SinusoidWind(amplitude=amplitude, frequency=PAPER_FREQUENCY, phase=0.0, direction=0.0)


@dataclass(frozen=True)
class RandomSinusoidWind(Section):
    """One sinusoid per episode with uniformly drawn parameters, plus an optional random mean.

    Each range is ``(low, high)`` (a single number fixes the value). Per episode, in this order:
    amplitude (m/s), frequency (Hz), phase (rad), direction (rad from +X_R toward +Y_R), mean speed
    (m/s, horizontal) and mean direction (rad). All six are always drawn, so the stream of draws
    does not depend on which ranges are degenerate. ``mean`` (3,) m/s is added on top.
    """

    amplitude: tuple[float, float] = span((0.0, 10.0), ge=0.0, le=WIND_SPEED_MAX, unit=" m/s")
    frequency: tuple[float, float] = span((0.2, 1.0), ge=0.0, le=WIND_FREQUENCY_MAX, unit=" Hz")
    phase: tuple[float, float] = span((0.0, 2.0 * math.pi))
    direction: tuple[float, float] = span((0.0, 2.0 * math.pi))
    mean_speed: tuple[float, float] = span((0.0, 0.0), ge=0.0)
    mean_direction: tuple[float, float] = span((0.0, 2.0 * math.pi))
    mean: tuple[float, float, float] = vector((0.0, 0.0, 0.0))

    def check(self) -> None:
        _speed_at_most("mean_speed", self.mean_speed[1] + float(np.linalg.norm(self.mean)), "its high end + |mean|")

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
class DrydenWind(Section):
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

    base: Any = custom(_wind_spec, default_factory=NoWind)
    wind_speed_20ft: float = number(TURBULENCE_LEVELS["light"], ge=0.0, le=WIND_SPEED_MAX, unit=" m/s")
    altitude: float = number(10.0, gt=0.0)
    airspeed: float | None = number(None, ge=0.0, le=WIND_SPEED_MAX, unit=" m/s", optional=True)
    # the simulator steps at 2 ms and interpolates the gusts linearly: finer samples add nothing but
    # memory and reset time (1e-7 s asked for 10^8 samples per episode)
    dt: float = number(0.01, ge=GUST_DT_MIN, unit=" s", low_note="the physics step is 0.002 s")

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
    "paper": SinusoidWind,  # only 'amplitude': the rest is the paper's
}


def _from_table(data: Any) -> Any:
    """``{"type": ..., **fields}``: a wind spec of that type (the path of an error is below ``wind``)."""
    data = dict(data)
    kind = data.pop("type", None)
    if kind not in _SPEC_TYPES:
        raise ConfigError(f"must be one of {', '.join(map(repr, sorted(_SPEC_TYPES)))}, got {kind!r}", "type")
    if kind == "paper":
        return build(SinusoidWind, {"amplitude": 9.0, **data}, frequency=PAPER_FREQUENCY, phase=0.0, direction=0.0,
                     mean=(0.0, 0.0, 0.0))
    return build(_SPEC_TYPES[kind], data)


def _wind(wind: Any) -> Any:
    if wind is None or (isinstance(wind, str) and wind.lower() in ("none", "calm")):
        return NoWind()
    if isinstance(wind, str):
        key = wind.lower()
        if key == "random":
            return RandomSinusoidWind()
        if key.startswith("paper-"):
            try:
                amp = float(key[len("paper-"):])
            except ValueError:
                raise ConfigError(f"expected 'paper-<amplitude m/s>' such as 'paper-9', got {wind!r}") from None
            return paper_wind(amp)
        raise ConfigError(f"unknown wind {wind!r}; use 'random', 'none', 'paper-3/5/7/9', a number, a table or a wind spec")
    if isinstance(wind, (int, float)) and not isinstance(wind, bool):
        return paper_wind(wind)
    if isinstance(wind, dict):
        return _from_table(wind)
    if isinstance(wind, WindSpec) and not isinstance(wind, type):
        return wind
    raise ConfigError(f"expected a string, number, table or an object with sample(rng, duration), got {wind!r}")


def _turbulence(turbulence: Any, base: Any) -> Any:
    if turbulence is None or turbulence is False:
        return base
    if isinstance(turbulence, DrydenWind):
        return dataclasses.replace(turbulence, base=base)
    if isinstance(turbulence, str):
        if turbulence.lower() not in TURBULENCE_LEVELS:
            raise ConfigError(f"expected one of {', '.join(map(repr, TURBULENCE_LEVELS))}, got {turbulence!r}")
        return DrydenWind(base=base, wind_speed_20ft=TURBULENCE_LEVELS[turbulence.lower()])
    if isinstance(turbulence, (int, float)) and not isinstance(turbulence, bool):
        return DrydenWind(base=base, wind_speed_20ft=turbulence)
    if isinstance(turbulence, dict):
        return build(DrydenWind, turbulence, base=base)
    raise ConfigError(f"expected None, 'light', 'moderate', 'severe', a number, a table or DrydenWind, got {turbulence!r}")


def make_wind(wind: Any = "random", turbulence: Any = None) -> Any:
    """A wind spec from the env keywords; a bad value raises ``ConfigError`` with its path
    (``wind.amplitude``, ``turbulence.dt``, ...).

    ``wind``: a spec object (anything with ``sample(rng, duration)``); ``None`` / ``"none"`` /
    ``"calm"``; ``"random"`` (:class:`RandomSinusoidWind` defaults); ``"paper-3"``, ``"paper-5"``,
    ``"paper-7"``, ``"paper-9"`` (or ``"paper-<A>"``, or a number A: :func:`paper_wind`); or a dict
    ``{"type": "none" | "sinusoid" | "random" | "paper", **fields}``.

    ``turbulence``: ``None`` (default, none); ``"light"`` / ``"moderate"`` / ``"severe"``; a number
    (W20, m/s); a dict of :class:`DrydenWind` fields (without ``base``); or a :class:`DrydenWind`
    (its own base is replaced by ``wind``).
    """
    try:
        spec = _wind(wind)
    except ConfigError as exc:
        raise exc.within("wind") from None
    try:
        return _turbulence(turbulence, spec)
    except ConfigError as exc:
        raise exc.within("turbulence") from None
