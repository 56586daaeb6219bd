"""Typed parameters with SI units: vehicle (Table 1), tether (Table 2), controller (Sections 3-4),
attitude loop, wind and simulation, with loading from TOML files in ``configs/`` and validation.

Every value the paper gives is its default. Values it does not give say where they come from.
A bad key, type or value raises ``ConfigError`` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field, fields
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
    """A configuration key, type or value that cannot be used; the message names the key."""


def _positive(name: str, value: float) -> None:
    if not value > 0.0 or not math.isfinite(value):
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not value >= 0.0 or not math.isfinite(value):
        raise ConfigError(f"{name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class VehicleParams:
    """The octocopter (Table 1, Castro et al. 2016a) and what the paper leaves out."""

    mass: float = 2.132  # kg, m (Table 1)
    gravity: float = 9.796  # m/s^2, g (Table 1)
    frame_area: float = 0.0185  # m^2, A_o section area (Table 1)
    frame_drag_coefficient: float = 0.98  # -, C_d (Table 1)
    inertia: tuple[float, float, float] = (0.0628, 0.0762, 0.1014)  # kg m^2, I_1..I_3 (Table 1)
    # Not in the paper: arm length from I_3 if half the mass sits at the rotor tips,
    # l = sqrt(I_3 / (0.5 m)) = 0.308 m, typical of a 2 kg octocopter (~0.6 m rotor-to-rotor).
    arm_length: float = 0.31  # m
    # Not in the paper: propeller reaction torque per newton of thrust; 0.01-0.02 m is typical of
    # 10-13 inch propellers (torque/thrust coefficient ratio c_Q D / c_T).
    yaw_torque_coefficient: float = 0.016  # m
    # Per-rotor limits consistent with the controller's thrust range: 8 x 5 N = f_max = 40 N.
    rotor_thrust_min: float = 0.0  # N
    rotor_thrust_max: float = 5.0  # N
    air_density: float = 1.225  # kg/m^3, ISA sea level (not given by the paper)

    def validate(self) -> None:
        for name in ("mass", "gravity", "frame_area", "arm_length", "yaw_torque_coefficient", "air_density"):
            _positive(f"vehicle.{name}", getattr(self, name))
        _non_negative("vehicle.frame_drag_coefficient", self.frame_drag_coefficient)
        if len(self.inertia) != 3:
            raise ConfigError(f"vehicle.inertia must have 3 values, got {len(self.inertia)}")
        for i, v in enumerate(self.inertia):
            _positive(f"vehicle.inertia[{i}]", v)
        _non_negative("vehicle.rotor_thrust_min", self.rotor_thrust_min)
        _positive("vehicle.rotor_thrust_max", self.rotor_thrust_max)
        if self.rotor_thrust_min >= self.rotor_thrust_max:
            raise ConfigError("vehicle.rotor_thrust_min must be below vehicle.rotor_thrust_max")


# Pa. Cable materials stop near 2.5e11 (steel, carbon fibre); episodes stay finite up to 1e13 (the
# paper's E is 2e9) and blow up at 2e15, so the bound keeps a factor of ten of margin.
YOUNG_MODULUS_MAX = 1e12


@dataclass(frozen=True)
class TetherParams:
    """The tether (Table 2, Azevedo et al. 2013)."""

    diameter: float = 10e-3  # m, d_c (Table 2)
    linear_density: float = 28e-3  # kg/m, lambda (Table 2)
    young_modulus: float = 2e9  # Pa, E (Table 2)
    damping: float = 650.0  # kg/s, d (Table 2)
    drag_coefficient: float = 0.98  # -, C_d (Table 2)
    length: float = 10.0  # m, L (Table 2)
    n_nodes: int = 9  # nodes from the anchor to the vehicle inclusive (Fig. 5: 9), n-1 elements
    tension_only: bool = True  # False: eq 8 literally, compressed elements push
    ground: bool = True  # nodes and vehicle stay above z = 0

    @property
    def axial_stiffness(self) -> float:
        """EA in N, A from the diameter (eq 8)."""
        return self.young_modulus * math.pi * (0.5 * self.diameter) ** 2

    def validate(self) -> None:
        for name in ("diameter", "linear_density", "young_modulus", "length"):
            _positive(f"tether.{name}", getattr(self, name))
        if self.young_modulus > YOUNG_MODULUS_MAX:
            raise ConfigError(f"tether.young_modulus must be at most {YOUNG_MODULUS_MAX:g} Pa (stiffer than any cable "
                              f"material; the integrator is checked up to there), got {self.young_modulus!r}")
        _non_negative("tether.damping", self.damping)
        _non_negative("tether.drag_coefficient", self.drag_coefficient)
        if isinstance(self.n_nodes, (bool, np.bool_)) or not isinstance(self.n_nodes, (int, np.integer)) or self.n_nodes < 2:
            raise ConfigError(f"tether.n_nodes must be an integer >= 2 (anchor and vehicle), got {self.n_nodes!r}")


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
class ControllerParams:
    """The saturated position controller (Sections 3-4)."""

    overshoot: float = 0.02  # -, M_p design target (Section 4)
    peak_time: float = 2.0  # s, t_p design target (Section 4)
    f_min: float = 2.0  # N (Section 4)
    f_max: float = 40.0  # N (Section 4)
    phi_max_deg: float = 30.0  # deg (Section 4)

    def gains(self) -> tuple[float, float, float, float]:
        """(k1, k2, k3, k4) from M_p and t_p (see ``control.saturated``)."""
        kp, kd = gains_from_design(self.overshoot, self.peak_time)
        return kp, kd, kp, kd

    def validate(self) -> None:
        if not 0.0 < self.overshoot < 1.0:
            raise ConfigError(f"controller.overshoot must be in (0, 1), got {self.overshoot!r}")
        _positive("controller.peak_time", self.peak_time)
        _non_negative("controller.f_min", self.f_min)
        _positive("controller.f_max", self.f_max)
        if self.f_min >= self.f_max:
            raise ConfigError(f"controller.f_min ({self.f_min}) must be below controller.f_max ({self.f_max})")
        if not 0.0 < self.phi_max_deg < 90.0:
            raise ConfigError(f"controller.phi_max_deg must be in (0, 90), got {self.phi_max_deg!r}")

    def to_array(self, vehicle: VehicleParams) -> np.ndarray:
        c = np.zeros(N_CONTROLLER)
        c[C_K1], c[C_K2], c[C_K3], c[C_K4] = self.gains()
        c[C_F_MIN], c[C_F_MAX] = self.f_min, self.f_max
        c[C_PHI_MAX] = math.radians(self.phi_max_deg)
        c[C_MASS], c[C_GRAVITY] = vehicle.mass, vehicle.gravity
        return c


@dataclass(frozen=True)
class AttitudeParams:
    """Inner attitude loop (not in the paper; see ``control.attitude``)."""

    mode: str = "geometric"  # "geometric" (through rotor torques) or "ideal" (Z_B = v at once)
    bandwidth: float = 20.0  # rad/s, w_a: 8x the position loop's natural frequency (2.5 rad/s)
    damping_ratio: float = 0.9  # -, zeta_a
    yaw: float = 0.0  # rad, commanded heading

    def validate(self) -> None:
        if self.mode not in ("geometric", "ideal"):
            raise ConfigError(f"attitude.mode must be 'geometric' or 'ideal', got {self.mode!r}")
        _positive("attitude.bandwidth", self.bandwidth)
        _positive("attitude.damping_ratio", self.damping_ratio)


@dataclass(frozen=True)
class SimParams:
    """Time steps and integrator."""

    sim_dt: float = 0.002  # s, physics step (the paper's T)
    integrator: str = "fixed"  # "fixed": one ROS2 step per sim_dt; "accurate": ``substeps`` per sim_dt
    substeps: int = 64  # ROS2 steps per sim_dt in the "accurate" mode (64: meets the Radau bars)

    def validate(self) -> None:
        _positive("sim.sim_dt", self.sim_dt)
        if isinstance(self.substeps, (bool, np.bool_)) or not isinstance(self.substeps, (int, np.integer)) or self.substeps < 1:
            raise ConfigError(f"sim.substeps must be an integer >= 1, got {self.substeps!r}")
        if self.integrator not in ("fixed", "accurate"):
            raise ConfigError(f"sim.integrator must be 'fixed' or 'accurate', got {self.integrator!r}")


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulator reads: one object, defaults = the paper."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    tether: TetherParams = field(default_factory=TetherParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    attitude: AttitudeParams = field(default_factory=AttitudeParams)
    sim: SimParams = field(default_factory=SimParams)
    tethered: bool = True

    def __post_init__(self) -> None:
        self.vehicle.validate()
        self.tether.validate()
        self.controller.validate()
        self.attitude.validate()
        self.sim.validate()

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
        return p

    def controller_array(self) -> np.ndarray:
        return self.controller.to_array(self.vehicle)


_SECTIONS = {
    "vehicle": VehicleParams,
    "tether": TetherParams,
    "controller": ControllerParams,
    "attitude": AttitudeParams,
    "sim": SimParams,
}


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        elif dataclasses.is_dataclass(v):
            out[k] = dataclasses.asdict(v)
        else:
            out[k] = v
    return out


def _coerce(section: str, cls: type, values: dict) -> Any:
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in values.items():
        where = f"{section}.{key}"
        if key not in known:
            raise ConfigError(f"unknown key {where!r}; known keys: {', '.join(sorted(known))}")
        default = known[key].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{where} must be true or false, got {value!r}")
        elif isinstance(default, int):
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ConfigError(f"{where} must be an integer, got {value!r}")
            value = int(value)
        elif isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{where} must be a number, got {value!r}")
            value = float(value)
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ConfigError(f"{where} must be a string, got {value!r}")
        elif isinstance(default, tuple):
            if not isinstance(value, (list, tuple)) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
            ):
                raise ConfigError(f"{where} must be a list of numbers, got {value!r}")
            value = tuple(float(x) for x in value)
        kwargs[key] = value
    return cls(**kwargs)


def from_dict(data: dict) -> SimConfig:
    """Build and validate a ``SimConfig`` from nested dicts (sections as in the TOML files)."""
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "tethered":
            if not isinstance(value, bool):
                raise ConfigError(f"tethered must be true or false, got {value!r}")
            kwargs[key] = value
        elif key in _SECTIONS:
            if not isinstance(value, dict):
                raise ConfigError(f"section {key!r} must be a table, got {value!r}")
            kwargs[key] = _coerce(key, _SECTIONS[key], value)
        else:
            raise ConfigError(f"unknown section {key!r}; known: tethered, {', '.join(_SECTIONS)}")
    return SimConfig(**kwargs)


def to_dict(cfg: SimConfig) -> dict:
    return dataclasses.asdict(cfg)


def load_config(path: str | Path) -> SimConfig:
    """Read a TOML file (sections ``[vehicle]``, ``[tether]``, ``[controller]``, ``[attitude]``, ``[sim]``)."""
    path = Path(path)
    with path.open("rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: {exc}") from exc
    try:
        return from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
