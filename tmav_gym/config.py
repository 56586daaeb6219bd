"""The one typed configuration layer: simulator, env, wind and training parameters, with SI units.

Simulator: vehicle (Table 1), tether (Table 2), controller (Sections 3-4), attitude loop and
simulation step. Every value the paper gives is its default; values it does not give say where
they come from. The env keywords (``envs._settings.EnvParams``), the wind specs (``envs.wind``)
and the training tables (``agents.train_ppo``) are declared with the same field rules and read by
the same :func:`build` and :func:`load_toml`.

Why stdlib dataclasses and not pydantic: the simulator parameters were already frozen dataclasses
that compare, hash and ``dataclasses.replace`` as callers expect; the rules needed (bounds, choices,
3-vectors, (low, high) spans, nested tables, error paths) fit in one small reader below; and the
package keeps no runtime dependency beyond numpy, numba and gymnasium.

A table is a frozen dataclass deriving from :class:`Section`; each field declares its rule with
:func:`number`, :func:`integer`, :func:`flag`, :func:`choice`, :func:`text`, :func:`vector`,
:func:`span`, :func:`table` or :func:`custom`. Defaults are built per instance (a list default
comes from a factory). A bad key or value raises :class:`ConfigError` whose message is the key's
full path and the reason, e.g. ``tether.young_modulus: must be > 0, got -1`` or
``configs/x.toml: ppo.batch_sise: unknown key; known: ...``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .physics import params as P
from .physics.params import C_F_MAX, C_F_MIN, C_GRAVITY, C_K1, C_K2, C_K3, C_K4, C_MASS, C_PHI_MAX, N_CONTROLLER

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A configuration key or value that cannot be used.

    ``path`` is the key's place (``tether.n_nodes``, ``vehicle.inertia[1]``, ``env.wind.amplitude``),
    ``source`` the file it came from (or None), ``reason`` what is wrong; the message joins them.
    """

    def __init__(self, reason: str, path: str = "", source: str | None = None):
        self.reason, self.path, self.source = reason, path, source
        super().__init__(": ".join(part for part in (source, path, reason) if part))

    def within(self, key: str) -> "ConfigError":
        """The same error seen from the table that holds ``key``: ``key`` is put before the path."""
        sep = "" if not self.path or self.path.startswith("[") else "."
        return ConfigError(self.reason, f"{key}{sep}{self.path}", self.source)

    def in_file(self, source: str | Path) -> "ConfigError":
        """The same error naming the file it came from (the innermost file, if one is named already)."""
        return self if self.source else ConfigError(self.reason, self.path, str(source))

    def __reduce__(self):  # pickles through the three parts (vector envs send errors across processes)
        return ConfigError, (self.reason, self.path, self.source)


# ---- field rules ---------------------------------------------------------------------------------

_RULE = "tmav_rule"  # the dataclass field metadata key that holds a field's Rule


@dataclass(frozen=True)
class Rule:
    """What one field accepts, and how its value is stored (numbers as float, vectors as tuples)."""

    kind: str  # number | integer | flag | choice | text | vector | span | table | custom
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    unit: str = ""  # said after a bound, e.g. " m/s"
    low_note: str = ""  # why the lower bound (gt, ge) is there, said with it
    high_note: str = ""  # why the upper bound (lt, le) is there
    options: tuple = ()  # choice
    size: int = 3  # vector
    scalar: bool = False  # vector: one number means that number in every entry
    optional: bool = False  # None is accepted (and kept)
    cls: Any = None  # table: the Section class
    parse: Callable[[Any], Any] | None = None  # custom: value -> stored value, or raises ConfigError

    def read(self, value: Any) -> Any:
        if value is None and self.optional:
            return None
        return _READERS[self.kind](self, value)

    def bound(self, v: float, value: Any) -> None:
        """Raise unless ``v`` (the number read from ``value``) is within the bounds."""
        for limit, inside, words, note in ((self.gt, lambda x: v > x, ">", self.low_note),
                                           (self.ge, lambda x: v >= x, ">=", self.low_note),
                                           (self.lt, lambda x: v < x, "<", self.high_note),
                                           (self.le, lambda x: v <= x, "at most", self.high_note)):
            if limit is not None and not inside(limit):
                why = f" ({note})" if note else ""
                raise ConfigError(f"must be {words} {limit:g}{self.unit}{why}, got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _read_number(rule: Rule, value: Any) -> float:
    if not _is_number(value):
        raise ConfigError(f"must be a number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range
        v = math.inf
    if not math.isfinite(v):
        raise ConfigError(f"must be finite, got {value!r}")
    rule.bound(v, value)
    return v


def _read_integer(rule: Rule, value: Any) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"must be an integer, got {value!r}")
    rule.bound(int(value), value)
    return int(value)


def _read_flag(rule: Rule, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"must be true or false, got {value!r}")
    return bool(value)


def _read_choice(rule: Rule, value: Any) -> str:
    if not isinstance(value, str) or value not in rule.options:
        raise ConfigError(f"must be one of {', '.join(map(repr, rule.options))}, got {value!r}")
    return value


def _read_text(rule: Rule, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"must be a string, got {value!r}")
    return value


def _entries(value: Any, size: int, what: str) -> list:
    if not isinstance(value, (list, tuple, np.ndarray)) or np.ndim(value) != 1 or len(value) != size:
        raise ConfigError(f"must be {what}, got {value!r}")
    return list(value)


def _read_vector(rule: Rule, value: Any) -> tuple[float, ...]:
    if rule.scalar and _is_number(value):
        value = (value,) * rule.size
    out = []
    for i, x in enumerate(_entries(value, rule.size, f"{rule.size} numbers")):
        try:
            out.append(_read_number(rule, x))
        except ConfigError as exc:
            raise exc.within(f"[{i}]") from None
    return tuple(out)


def _read_span(rule: Rule, value: Any) -> tuple[float, float]:
    """A (low, high) pair with low <= high; one number means (x, x). ``ge``/``gt`` bound the low
    end, ``le``/``lt`` the high end."""
    pair = (value, value) if _is_number(value) else _entries(value, 2, "a number or a (low, high) pair")
    lo, hi = (_read_number(Rule("number"), x) for x in pair)
    if lo > hi:
        raise ConfigError(f"must have low <= high, got {value!r}")
    dataclasses.replace(rule, lt=None, le=None).bound(lo, value)
    dataclasses.replace(rule, gt=None, ge=None).bound(hi, value)
    return lo, hi


_READERS: dict[str, Callable[[Rule, Any], Any]] = {
    "number": _read_number,
    "integer": _read_integer,
    "flag": _read_flag,
    "choice": _read_choice,
    "text": _read_text,
    "vector": _read_vector,
    "span": _read_span,
    "table": lambda rule, value: build(rule.cls, value),
    "custom": lambda rule, value: rule.parse(value),
}


def _field(rule: Rule, default: Any = MISSING, default_factory: Any = MISSING) -> Any:
    return field(default=default, default_factory=default_factory, metadata={_RULE: rule})


def number(default: Any = MISSING, **bounds: Any) -> Any:
    """A finite real number (stored as float); bounds ``gt``, ``ge``, ``lt``, ``le``, with ``unit``,
    ``low_note`` and ``high_note`` (why a bound is there); ``optional=True`` accepts None."""
    return _field(Rule("number", **bounds), default)


def integer(default: Any = MISSING, **bounds: Any) -> Any:
    """An integer (not a bool, not a float), with the bounds of :func:`number`."""
    return _field(Rule("integer", **bounds), default)


def flag(default: Any = MISSING, optional: bool = False) -> Any:
    return _field(Rule("flag", optional=optional), default)


def choice(default: Any, options: tuple[str, ...], optional: bool = False) -> Any:
    return _field(Rule("choice", options=tuple(options), optional=optional), default)


def text(default: Any = MISSING, optional: bool = False) -> Any:
    return _field(Rule("text", optional=optional), default)


def vector(default: Any = MISSING, size: int = 3, scalar: bool = False, **bounds: Any) -> Any:
    """``size`` finite numbers (stored as a tuple of floats), each within the bounds."""
    return _field(Rule("vector", size=size, scalar=scalar, **bounds), default)


def span(default: Any = MISSING, **bounds: Any) -> Any:
    """A (low, high) pair of numbers, or one number for (x, x); see ``_read_span`` for the bounds."""
    return _field(Rule("span", **bounds), default)


def table(cls: type, optional: bool = False) -> Any:
    """A nested table: a ``cls`` instance or a mapping of its fields; the default is ``cls()``
    (None when ``optional``)."""
    rule = Rule("table", cls=cls, optional=optional)
    return _field(rule, default=None) if optional else _field(rule, default_factory=cls)


def custom(parse: Callable[[Any], Any], default: Any = MISSING, default_factory: Any = MISSING) -> Any:
    """A value ``parse`` reads (returning what is stored, raising ConfigError with the path below the field)."""
    return _field(Rule("custom", parse=parse), default, default_factory)


class Section:
    """Base of the typed tables: on construction each field is read by its rule (and stored in its
    normal form), then :meth:`check` tests the rules that join fields."""

    def __post_init__(self) -> None:
        for f in fields(self):
            rule = f.metadata.get(_RULE)
            if rule is None:
                continue
            try:
                value = rule.read(getattr(self, f.name))
            except ConfigError as exc:
                raise exc.within(f.name) from None
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Rules across fields; raise ``ConfigError(reason, path=the field to blame)``."""


def known_keys(cls: type) -> list[str]:
    """The keys a table of ``cls`` may hold."""
    return [f.name for f in fields(cls) if f.init]


def check_keys(data: Mapping, known: list[str] | set[str]) -> None:
    """Raise for the first key of ``data`` that is not ``known``, naming it."""
    for key in data:
        if key not in known:
            raise ConfigError(f"unknown key; known: {', '.join(sorted(known))}", str(key))


def build(cls: type, data: Any, **given: Any) -> Any:
    """A ``cls`` (a :class:`Section`) from a mapping of its fields; missing keys take their defaults.
    ``given`` fields are set by the caller and are not accepted from ``data``."""
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"must be a table, got {data!r}")
    check_keys(data, set(known_keys(cls)) - set(given))
    required = [f.name for f in fields(cls) if f.init and f.default is MISSING and f.default_factory is MISSING]
    for key in required:
        if key not in data and key not in given:
            raise ConfigError("missing (no default)", key)
    return cls(**data, **given)


def load_toml(path: str | Path) -> dict:
    """The one TOML reader: the file's tables as dicts; a missing, unreadable or invalid file is a
    ConfigError naming it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("config file not found", source=str(path)) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror})", source=str(path)) from None
    return parse_toml(text, source=str(path))


def parse_toml(text: str, source: str = "<text>") -> dict:
    """``load_toml`` for TOML text (e.g. a config rewritten in memory); invalid TOML is a ConfigError
    naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", source=source) from None


def load(cls: type, path: str | Path, **given: Any) -> Any:
    """A ``cls`` from a TOML file, errors naming the file and the key."""
    try:
        return build(cls, load_toml(path), **given)
    except ConfigError as exc:
        raise exc.in_file(path) from None


# ---- the simulator -------------------------------------------------------------------------------


@dataclass(frozen=True)
class VehicleParams(Section):
    """The octocopter (Table 1, Castro et al. 2016a) and what the paper leaves out."""

    mass: float = number(2.132, gt=0.0)  # kg, m (Table 1)
    gravity: float = number(9.796, gt=0.0)  # m/s^2, g (Table 1)
    frame_area: float = number(0.0185, gt=0.0)  # m^2, A_o section area (Table 1)
    frame_drag_coefficient: float = number(0.98, ge=0.0)  # -, C_d (Table 1)
    inertia: tuple[float, float, float] = vector((0.0628, 0.0762, 0.1014), gt=0.0)  # kg m^2, I_1..I_3 (Table 1)
    # Not in the paper: arm length from I_3 if half the mass sits at the rotor tips,
    # l = sqrt(I_3 / (0.5 m)) = 0.308 m, typical of a 2 kg octocopter (~0.6 m rotor-to-rotor).
    arm_length: float = number(0.31, gt=0.0)  # m
    # Not in the paper: propeller reaction torque per newton of thrust; 0.01-0.02 m is typical of
    # 10-13 inch propellers (torque/thrust coefficient ratio c_Q D / c_T).
    yaw_torque_coefficient: float = number(0.016, gt=0.0)  # m
    # Per-rotor limits consistent with the controller's thrust range: 8 x 5 N = f_max = 40 N.
    rotor_thrust_min: float = number(0.0, ge=0.0)  # N
    rotor_thrust_max: float = number(5.0, gt=0.0)  # N
    air_density: float = number(1.225, gt=0.0)  # kg/m^3, ISA sea level (not given by the paper)

    def check(self) -> None:
        if self.rotor_thrust_min >= self.rotor_thrust_max:
            raise ConfigError(f"must be below rotor_thrust_max = {self.rotor_thrust_max} N, got {self.rotor_thrust_min!r}",
                              "rotor_thrust_min")


# Pa. Cable materials stop near 2.5e11 (steel, carbon fibre); episodes stay finite up to 1e13 (the
# paper's E is 2e9) and blow up at 2e15, so the bound keeps a factor of ten of margin.
YOUNG_MODULUS_MAX = 1e12


@dataclass(frozen=True)
class TetherParams(Section):
    """The tether (Table 2, Azevedo et al. 2013)."""

    diameter: float = number(10e-3, gt=0.0)  # m, d_c (Table 2)
    linear_density: float = number(28e-3, gt=0.0)  # kg/m, lambda (Table 2)
    young_modulus: float = number(  # Pa, E (Table 2)
        2e9, gt=0.0, le=YOUNG_MODULUS_MAX, unit=" Pa",
        high_note="stiffer than any cable material; the integrator is checked up to there")
    damping: float = number(650.0, ge=0.0)  # kg/s, d (Table 2)
    drag_coefficient: float = number(0.98, ge=0.0)  # -, C_d (Table 2)
    length: float = number(10.0, gt=0.0)  # m, L (Table 2)
    # nodes from the anchor to the vehicle inclusive (Fig. 5: 9), n-1 elements
    n_nodes: int = integer(9, ge=2, low_note="anchor and vehicle")
    tension_only: bool = flag(True)  # False: eq 8 literally, compressed elements push
    ground: bool = flag(True)  # nodes and vehicle stay above z = 0

    @property
    def axial_stiffness(self) -> float:
        """EA in N, A from the diameter (eq 8)."""
        return self.young_modulus * math.pi * (0.5 * self.diameter) ** 2


def gains_from_design(overshoot: float, peak_time_s: float) -> tuple[float, float]:
    """(k_p, k_d) of a second-order response with overshoot M_p (fraction) and peak time t_p (s).

    When no saturation is active, each axis of the paper's controller obeys
    e_ddot + k_d e_dot + k_p e = 0, a second-order system with natural frequency w_n and damping
    ratio zeta, so the standard relations apply:

        M_p = exp(-zeta pi / sqrt(1 - zeta^2))   =>  zeta = -ln M_p / sqrt(pi^2 + ln^2 M_p)
        t_p = pi / (w_n sqrt(1 - zeta^2))        =>  w_n  = pi / (t_p sqrt(1 - zeta^2))
        k_p = w_n^2,  k_d = 2 zeta w_n

    For M_p = 0.02, t_p = 2 s: zeta = 0.7797, w_n = 2.508 rad/s, k1 = k3 = 6.292 1/s^2,
    k2 = k4 = 3.912 1/s; the same pair serves height (k1, k2) and horizontal position (k3, k4).
    """

    if not 0.0 < overshoot < 1.0:
        raise ValueError(f"overshoot must be in (0, 1), got {overshoot}")
    if peak_time_s <= 0.0:
        raise ValueError(f"peak_time_s must be positive, got {peak_time_s}")
    ln_mp = math.log(overshoot)
    zeta = -ln_mp / math.sqrt(math.pi**2 + ln_mp**2)
    wn = math.pi / (peak_time_s * math.sqrt(1.0 - zeta**2))
    return wn * wn, 2.0 * zeta * wn


@dataclass(frozen=True)
class ControllerParams(Section):
    """The saturated position controller (Sections 3-4)."""

    overshoot: float = number(0.02, gt=0.0, lt=1.0)  # -, M_p design target (Section 4)
    peak_time: float = number(2.0, gt=0.0)  # s, t_p design target (Section 4)
    f_min: float = number(2.0, ge=0.0)  # N (Section 4)
    f_max: float = number(40.0, gt=0.0)  # N (Section 4)
    phi_max_deg: float = number(30.0, gt=0.0, lt=90.0)  # deg (Section 4)

    def check(self) -> None:
        if self.f_min >= self.f_max:
            raise ConfigError(f"must be below f_max = {self.f_max} N, got {self.f_min!r}", "f_min")

    def gains(self) -> tuple[float, float, float, float]:
        """(k1, k2, k3, k4) from M_p and t_p (see ``control.saturated``)."""
        kp, kd = gains_from_design(self.overshoot, self.peak_time)
        return kp, kd, kp, kd

    def to_array(self, vehicle: VehicleParams) -> np.ndarray:
        c = np.zeros(N_CONTROLLER)
        c[C_K1], c[C_K2], c[C_K3], c[C_K4] = self.gains()
        c[C_F_MIN], c[C_F_MAX] = self.f_min, self.f_max
        c[C_PHI_MAX] = math.radians(self.phi_max_deg)
        c[C_MASS], c[C_GRAVITY] = vehicle.mass, vehicle.gravity
        return c


@dataclass(frozen=True)
class WinchParams(Section):
    """A ground winch at the anchor (``physics.winch``; not in the paper, its future work). Off by
    default: the paper's fixed tether. The tether's ``length`` is then the paid-out length at the start."""

    enabled: bool = flag(False)
    speed_max: float = number(2.0, gt=0.0)  # m/s, pay-out / reel-in limit (tethered-drone winches: 1-3 m/s)
    accel_max: float = number(4.0, gt=0.0)  # m/s^2, the speed loop's acceleration limit
    speed_gain: float = number(10.0, gt=0.0)  # 1/s, speed loop: drum acceleration per m/s of speed error
    torque_max: float = number(3.0, gt=0.0)  # N m, motor torque limit (60 N on the cable at the radius below)
    drum_radius: float = number(0.05, gt=0.0)  # m
    drum_inertia: float = number(0.005, gt=0.0)  # kg m^2, drum + motor (2 kg on the cable)
    # shortest / longest paid-out length. 3 m with 9 nodes: the fixed integrator is stable down to
    # elements of about 0.31 m at 2 ms (``sim.MAX_NODES_FIXED``: 33 nodes on 10 m)
    length_min: float = number(3.0, gt=0.0)  # m
    length_max: float = number(30.0, gt=0.0)  # m

    def check(self) -> None:
        if self.length_min >= self.length_max:
            raise ConfigError(f"must be below length_max = {self.length_max} m, got {self.length_min!r}", "length_min")


# s/m, the largest physics step per unstretched element length the fixed integrator is stable at
# with margin: ``sim.MAX_NODES_FIXED`` (33) nodes on the paper's 10 m at 2 ms (a test ties them)
FIXED_STEP_PER_ELEMENT_MAX = 0.002 * 32 / 10.0

ATTITUDE_MODES = ("geometric", "ideal")
INTEGRATORS = ("fixed", "accurate")


@dataclass(frozen=True)
class AttitudeParams(Section):
    """Inner attitude loop (not in the paper; see ``control.attitude``)."""

    mode: str = choice("geometric", ATTITUDE_MODES)  # "geometric" (through rotor torques) or "ideal" (Z_B = v at once)
    bandwidth: float = number(20.0, gt=0.0)  # rad/s, w_a: 8x the position loop's natural frequency (2.5 rad/s)
    damping_ratio: float = number(0.9, gt=0.0)  # -, zeta_a
    yaw: float = number(0.0)  # rad, commanded heading


@dataclass(frozen=True)
class SimParams(Section):
    """Time steps and integrator."""

    sim_dt: float = number(0.002, gt=0.0)  # s, physics step (the paper's T)
    integrator: str = choice("fixed", INTEGRATORS)  # "fixed": one ROS2 step per sim_dt; "accurate": ``substeps`` per sim_dt
    substeps: int = integer(64, ge=1)  # ROS2 steps per sim_dt in the "accurate" mode (64: meets the Radau bars)


@dataclass(frozen=True)
class SimConfig(Section):
    """Everything the simulator reads: one object, defaults = the paper."""

    vehicle: VehicleParams = table(VehicleParams)
    tether: TetherParams = table(TetherParams)
    controller: ControllerParams = table(ControllerParams)
    attitude: AttitudeParams = table(AttitudeParams)
    sim: SimParams = table(SimParams)
    winch: WinchParams = table(WinchParams)
    tethered: bool = flag(True)

    def check(self) -> None:
        w, t = self.winch, self.tether
        if not w.enabled:
            return
        if not self.tethered:
            raise ConfigError("a winch needs the tether (tethered = true)", "winch.enabled")
        if not w.length_min <= t.length <= w.length_max:
            raise ConfigError(f"the paid-out length at the start must be within the winch's [{w.length_min}, "
                              f"{w.length_max}] m, got {t.length!r}", "tether.length")
        ratio = self.sim.sim_dt * (t.n_nodes - 1) / w.length_min
        if self.sim.integrator == "fixed" and ratio > FIXED_STEP_PER_ELEMENT_MAX:
            raise ConfigError(
                f"{t.n_nodes} nodes on {w.length_min} m at sim_dt = {self.sim.sim_dt} s: step / element length "
                f"{ratio:.4f} s/m is beyond the fixed integrator's {FIXED_STEP_PER_ELEMENT_MAX} s/m; lengthen "
                "length_min, use fewer nodes or the accurate integrator", "winch.length_min")

    @property
    def n_nodes(self) -> int:
        """Nodes in the state: the tether's, or 2 (no interior node) in free flight."""
        return self.tether.n_nodes if self.tethered else 2

    def replace(self, **sections: Any) -> "SimConfig":
        """A copy with whole sections or fields of sections replaced, e.g. ``replace(tether={"n_nodes": 40})``."""
        return from_dict(_merge(to_dict(self), sections))

    def params_array(self) -> np.ndarray:
        """The flat parameter vector the kernels read (``physics.params``)."""
        v, t, a = self.vehicle, self.tether, self.attitude
        p = np.zeros(P.N_PARAMS)
        p[P.P_MASS], p[P.P_GRAVITY] = v.mass, v.gravity
        p[P.P_FRAME_AREA], p[P.P_FRAME_CD] = v.frame_area, v.frame_drag_coefficient
        p[P.P_I1], p[P.P_I2], p[P.P_I3] = v.inertia
        p[P.P_ARM], p[P.P_YAW_COEF] = v.arm_length, v.yaw_torque_coefficient
        p[P.P_ROTOR_MIN], p[P.P_ROTOR_MAX] = v.rotor_thrust_min, v.rotor_thrust_max
        p[P.P_RHO] = v.air_density
        p[P.P_TETHER_ON] = 1.0 if self.tethered else 0.0
        p[P.P_EA], p[P.P_DAMPING] = t.axial_stiffness, t.damping
        p[P.P_LINEAR_DENSITY], p[P.P_TETHER_DIAM] = t.linear_density, t.diameter
        p[P.P_TETHER_CD], p[P.P_TETHER_LENGTH] = t.drag_coefficient, t.length
        p[P.P_TENSION_ONLY] = 1.0 if t.tension_only else 0.0
        p[P.P_GROUND_ON] = 1.0 if t.ground else 0.0
        for k, inertia in enumerate(v.inertia):
            p[P.P_ATT_KR1 + k] = inertia * a.bandwidth**2
            p[P.P_ATT_KW1 + k] = 2.0 * a.damping_ratio * a.bandwidth * inertia
        p[P.P_ATT_IDEAL] = 1.0 if a.mode == "ideal" else 0.0
        p[P.P_YAW_CMD] = a.yaw
        w = self.winch
        p[P.P_WINCH_ON] = 1.0 if (w.enabled and self.tethered) else 0.0
        p[P.P_WINCH_SPEED_MAX], p[P.P_WINCH_ACCEL_MAX], p[P.P_WINCH_GAIN] = w.speed_max, w.accel_max, w.speed_gain
        p[P.P_WINCH_TORQUE_MAX], p[P.P_DRUM_RADIUS], p[P.P_DRUM_INERTIA] = w.torque_max, w.drum_radius, w.drum_inertia
        p[P.P_LENGTH_MIN], p[P.P_LENGTH_MAX] = w.length_min, w.length_max
        return p

    def controller_array(self) -> np.ndarray:
        return self.controller.to_array(self.vehicle)


def _merge(base: dict, over: Mapping) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        elif dataclasses.is_dataclass(v):
            out[k] = dataclasses.asdict(v)
        else:
            out[k] = v
    return out


def from_dict(data: Mapping) -> SimConfig:
    """Build and validate a ``SimConfig`` from nested dicts (sections as in the TOML files)."""
    return build(SimConfig, data)


def to_dict(cfg: SimConfig) -> dict:
    return dataclasses.asdict(cfg)


def load_config(path: str | Path) -> SimConfig:
    """Read a TOML file (sections ``[vehicle]``, ``[tether]``, ``[controller]``, ``[attitude]``, ``[sim]``,
    and ``tethered``); what it leaves out keeps the paper's value."""
    return load(SimConfig, path)
