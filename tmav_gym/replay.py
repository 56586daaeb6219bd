"""Rerun replay of tethered-octocopter episodes: one ``.rrd`` file, several episodes side by side.

An *episode* is a plain dict of numpy arrays over ``T`` control steps (SI units, world frame
``S_R``, Z up)::

    time            (T,)        s, strictly increasing
    position        (T, 3)      m, vehicle centre of mass
    quaternion      (T, 4)      scalar first (w, x, y, z), body -> world       [default: identity]
    target          (3,)        m  (or (T, 3) for a moving target)
    tether_nodes    (T, n, 3)   m, node 0 = anchor, node n-1 = vehicle          [absent/None: free flight]
    tether_tension  (T,)        N at the vehicle
    anchor_tension  (T,)        N at the anchor
    element_tension (T, n-1)    N per element (tether colouring)
    thrust_vector   (T, 3)      N, world frame
    wind            (T, 3)      m/s at the vehicle
    position_error  (T, 3)      m                                  [default: position - target]
    rms_error       (T,)        m, eq. 26
    action          (T,) | (T, k)
    reward          (T,)
    tilt            (T,)        rad                                [default: from the quaternion]
    arm_length      scalar      m, for drawing                     [default: 0.35]
    paid_out_length (T,)        m, a ground winch's paid-out (unstretched) cable length  [winch only]
    paid_out_rate   (T,)        m/s, + pays out                                          [winch only]
    drum_command    (T,)        m/s, the step's commanded drum speed                     [winch only]
    drum_tension    (T,)        N, the winch's load cell at the drum                     [winch only]

Only ``time`` and ``position`` are required; every other entry is drawn/plotted when present.
Any of the four winch entries makes the episode a winch episode: the drum is drawn at the anchor
and the winch plots are added; without them the recording has none of the winch entities.

* :class:`EpisodeBuffer` collects per-step ``info`` dicts into such an episode. It is pure
  numpy: the env never imports this module, and nothing here costs anything when unused.
* :func:`record_episodes` writes one ``.rrd`` with an entity subtree ``/<name>`` per episode on
  the ``sim_time`` timeline, plus a default blueprint (3D views beside a grid of plots that
  overlay all episodes).
* :func:`read_recording` / :func:`read_component` load a ``.rrd`` back headless (tests, checks).
* :func:`log_scene_static` / :func:`send_scene` log the 3D scene of an episode's steps; the live
  view of ``render_mode="human"`` (:mod:`tmav_gym.render`) logs its scene with them too.

``rerun-sdk`` is imported lazily, inside the functions that need it, so ``import
tmav_gym.replay`` works without it.

Entity layout, per episode ``N``::

    /N/world                   ViewCoordinates (Z up)
    /N/world/ground            flat box (static)        /N/world/grid      grid lines (static)
    /N/world/anchor            point (static)           /N/world/target    point
    /N/world/drum              winch only: the drum at the anchor (static cylinder), coloured by
                               drum_tension on the tether ramp, labelled with length and rate
    /N/world/tether            one line strip per element, coloured by tension (blue low, red high)
    /N/world/tether/nodes      node points
    /N/world/vehicle           Transform3D (translation + quaternion) of the body frame
    /N/world/vehicle/arms      8 arms at 45 deg (static, body frame; arm 0 along X_B is red)
    /N/world/vehicle/rotors    8 rotor discs (static, body frame)
    /N/world/vehicle/hub       centre box (static, body frame)
    /N/world/thrust            arrow from the vehicle, thrust_vector * thrust_scale
    /N/world/wind              arrow from the vehicle, wind * wind_scale
    /N/world/trail             the path flown so far (decimated to <= trail_points vertices)
    /N/plots/{position_error, rms_error, tension, thrust, tilt, wind_speed, action, reward}
    /N/plots/{paid_out_length, drum_speed (rate, command), load_cells (vehicle, drum)}  winch only
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import time as _time
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_ARM_LENGTH",
    "EPISODE_KEYS",
    "TIMELINE",
    "WINCH_KEYS",
    "EpisodeBuffer",
    "read_component",
    "read_recording",
    "record_episodes",
    "tension_colors",
]

TIMELINE = "sim_time"
DEFAULT_ARM_LENGTH = 0.35
N_ARMS = 8

#: Per-step keys collected by :class:`EpisodeBuffer` (``arm_length`` is a per-episode scalar).
EPISODE_KEYS = (
    "time",
    "position",
    "quaternion",
    "target",
    "tether_nodes",
    "tether_tension",
    "anchor_tension",
    "element_tension",
    "thrust_vector",
    "wind",
    "position_error",
    "rms_error",
    "action",
    "reward",
    "tilt",
    "paid_out_length",
    "paid_out_rate",
    "drum_command",
    "drum_tension",
)

#: The winch's entries (of :data:`EPISODE_KEYS`): any of them makes an episode a winch episode.
WINCH_KEYS = ("paid_out_length", "paid_out_rate", "drum_command", "drum_tension")

_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")

# Plots: entity name under /<episode>/plots -> view title. Order is the order of the blueprint grid.
_PLOTS = {
    "position_error": "Position error (m)",
    "rms_error": "RMS error, eq. 26 (m)",
    "tension": "Tether tension (N)",
    "paid_out_length": "Paid-out length (m)",
    "drum_speed": "Drum speed: rate, command (m/s)",
    "load_cells": "Load cells: vehicle, drum (N)",
    "thrust": "Thrust |F| (N)",
    "tilt": "Tilt (deg)",
    "wind_speed": "Wind speed (m/s)",
    "action": "Action",
    "reward": "Reward",
}

_EPISODE_COLORS = np.array(
    [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (148, 103, 189),
        (214, 39, 40),
        (23, 190, 207),
        (140, 86, 75),
        (227, 119, 194),
    ],
    dtype=float,
)
_COMPONENT_COLORS = np.array([(230, 60, 60), (60, 180, 75), (60, 110, 230), (200, 160, 30)], dtype=float)
# Blue (low) -> light grey -> red (high): the end and mid points of matplotlib's "coolwarm".
_COOLWARM = np.array([(59, 76, 192), (221, 221, 221), (180, 4, 38)], dtype=float)

# Scene colours (RGB), shared with the live views of tmav_gym.render.
GROUND_COLOR = [96, 104, 96]
GRID_COLOR = [150, 160, 150]
TARGET_COLOR = [40, 200, 60]
ANCHOR_COLOR = [40, 40, 40]
NODE_COLOR = [60, 60, 60]
THRUST_COLOR = [255, 140, 0]
WIND_COLOR = [0, 190, 220]
ARM_COLORS = [[220, 40, 40]] + [[70, 70, 70]] * (N_ARMS - 1)  # arm 0 along X_B: red
ROTOR_COLORS = [[90, 150, 230] if i % 2 == 0 else [230, 170, 60] for i in range(N_ARMS)]  # spin sense
ROTOR_RADIUS = 0.35  # rotor disc radius per arm length
# The winch drum as drawn (m): a symbol, larger than a real drum (5 cm radius) so that it shows at
# the scale of a 10 m tether; its axis is horizontal along Y, its centre at the anchor.
DRUM_DRAW_RADIUS = 0.25
DRUM_DRAW_WIDTH = 0.6
DRUM_AXIS = (0.0, 1.0, 0.0)


# --------------------------------------------------------------------------------------------
# rerun import


def _import_rerun() -> Any:
    try:
        import rerun as rr
    except ImportError as exc:  # pragma: no cover - exercised only without rerun installed
        raise ImportError(
            "Replay needs rerun-sdk: pip install 'tmav-gym[replay]' (or pip install rerun-sdk)"
        ) from exc
    return rr


# --------------------------------------------------------------------------------------------
# collecting episodes


class EpisodeBuffer:
    """Collects per-step ``info`` dicts into an episode dict (see the module docstring).

    ``append(info, action=None, reward=None)`` copies the known keys (:data:`EPISODE_KEYS`, plus
    ``arm_length``) out of ``info``, so the env may reuse its arrays. ``action`` / ``reward``
    override the entries of ``info``. ``info`` must carry ``time`` unless ``dt`` is given, in which
    case step ``k`` without a ``time`` gets ``t0 + k * dt``.

    Steps that lack a key other steps have (e.g. the reset step has no action/reward) are filled
    with NaN, which the plots show as gaps. ``target`` collapses to shape (3,) when constant.
    """

    __slots__ = ("_arm_length", "_steps", "dt", "t0")

    def __init__(self, *, dt: float | None = None, t0: float = 0.0, arm_length: float | None = None):
        self.dt = None if dt is None else float(dt)
        self.t0 = float(t0)
        self._arm_length = None if arm_length is None else float(arm_length)
        self._steps: list[dict[str, Any]] = []

    def __len__(self) -> int:
        return len(self._steps)

    def clear(self) -> None:
        self._steps.clear()

    def append(self, info: Mapping[str, Any], action: Any = None, reward: Any = None) -> None:
        if not isinstance(info, Mapping):
            raise TypeError(f"EpisodeBuffer.append: info must be a mapping, got {type(info).__name__}")
        step: dict[str, Any] = {}
        for key in EPISODE_KEYS:
            value = info.get(key)
            if value is not None and np.size(value) > 0:  # free flight's tether_nodes are (0, 3): no tether
                step[key] = np.array(value, dtype=float)  # a copy: the env may reuse its buffers
        if action is not None:
            step["action"] = np.array(action, dtype=float)
        if reward is not None:
            step["reward"] = np.array(reward, dtype=float)
        if "time" not in step:
            if self.dt is None:
                raise KeyError(
                    "EpisodeBuffer.append: info has no 'time'; add it to info or build the buffer "
                    "with EpisodeBuffer(dt=...)"
                )
            step["time"] = np.array(self.t0 + len(self._steps) * self.dt)
        if info.get("arm_length") is not None:
            self._arm_length = float(info["arm_length"])
        self._steps.append(step)

    def episode(self) -> dict[str, Any]:
        """The collected steps as an episode dict of stacked arrays (a new dict each call)."""
        if not self._steps:
            raise ValueError("EpisodeBuffer.episode: no steps were appended")
        out: dict[str, Any] = {}
        for key in EPISODE_KEYS:
            values = [s.get(key) for s in self._steps]
            present = [v for v in values if v is not None]
            if not present:
                continue
            shape = present[0].shape
            if any(v.shape != shape for v in present):
                shapes = sorted({v.shape for v in present})
                raise ValueError(f"EpisodeBuffer.episode: {key!r} changes shape between steps: {shapes}")
            if len(present) != len(values):
                fill = np.full(shape, np.nan)
                values = [fill if v is None else v for v in values]
            out[key] = np.stack(values)
        target = out.get("target")
        if target is not None and np.all(target == target[0]):
            out["target"] = target[0].copy()
        if self._arm_length is not None:
            out["arm_length"] = self._arm_length
        return out


# --------------------------------------------------------------------------------------------
# validation


def _as_array(name: str, key: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"episode {name!r}: {key!r} is not numeric ({exc})") from None
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape, strict=False)):
        dims = ", ".join("*" if s is None else str(s) for s in shape)
        want = f"({dims},)" if len(shape) == 1 else f"({dims})"
        raise ValueError(f"episode {name!r}: {key!r} has shape {arr.shape}, expected {want}")
    return arr


def _normalize_episode(name: str, ep: Any) -> dict[str, Any]:
    """Validate one episode and fill the derived entries; returns a new dict of float arrays."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(
            f"episode name {name!r} is not a valid entity-path part: use letters, digits, '_', '-' or '.'"
        )
    if not isinstance(ep, Mapping):
        raise TypeError(f"episode {name!r} must be a dict of arrays, got {type(ep).__name__}")
    for key in ("time", "position"):
        if ep.get(key) is None:
            raise ValueError(f"episode {name!r} has no {key!r} (required: 'time' (T,) and 'position' (T, 3))")

    t = _as_array(name, "time", ep["time"], (None,))
    T = t.shape[0]
    if T == 0:
        raise ValueError(f"episode {name!r} is empty (T = 0)")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"episode {name!r}: 'time' contains NaN/inf")
    if T > 1 and not np.all(np.diff(t) > 0):
        raise ValueError(f"episode {name!r}: 'time' must be strictly increasing")

    out: dict[str, Any] = {"time": t, "T": T}
    out["position"] = _as_array(name, "position", ep["position"], (T, 3))

    def opt(key: str, shape: tuple[int | None, ...]) -> np.ndarray | None:
        v = ep.get(key)
        return None if v is None else _as_array(name, key, v, shape)

    q = opt("quaternion", (T, 4))
    out["has_quaternion"] = q is not None
    if q is None:
        q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if not np.all(norm > 0):
        raise ValueError(f"episode {name!r}: 'quaternion' has zero-norm rows")
    out["quaternion"] = q / norm

    target = ep.get("target")
    if target is not None:
        target = np.asarray(target, dtype=float)
        if target.shape != (3,):
            target = _as_array(name, "target", target, (T, 3))
    out["target"] = target

    nodes = ep.get("tether_nodes")
    if nodes is not None:
        nodes = _as_array(name, "tether_nodes", nodes, (T, None, 3))
        if nodes.shape[1] < 2:
            raise ValueError(f"episode {name!r}: 'tether_nodes' needs at least 2 nodes, got {nodes.shape[1]}")
    out["tether_nodes"] = nodes
    et = ep.get("element_tension")
    out["element_tension"] = (
        None if et is None or nodes is None else _as_array(name, "element_tension", et, (T, nodes.shape[1] - 1))
    )

    for key in ("tether_tension", "anchor_tension", "rms_error", "reward", "tilt", *WINCH_KEYS):
        out[key] = opt(key, (T,))
    out["winch"] = any(out[key] is not None for key in WINCH_KEYS)
    for key in ("thrust_vector", "wind", "position_error"):
        out[key] = opt(key, (T, 3))

    action = ep.get("action")
    if action is not None:
        action = np.asarray(action, dtype=float)
        action = _as_array(name, "action", action[:, None] if action.ndim == 1 else action, (T, None))
    out["action"] = action

    arm = ep.get("arm_length", DEFAULT_ARM_LENGTH)
    arm = DEFAULT_ARM_LENGTH if arm is None else float(arm)
    if not (math.isfinite(arm) and arm > 0):
        raise ValueError(f"episode {name!r}: 'arm_length' must be a positive number, got {arm}")
    out["arm_length"] = arm

    # derived entries
    if out["position_error"] is None and target is not None:
        out["position_error"] = out["position"] - target
    if out["tilt"] is None and out["has_quaternion"]:
        x, y = out["quaternion"][:, 1], out["quaternion"][:, 2]
        out["tilt"] = np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))
    return out


# --------------------------------------------------------------------------------------------
# colours and geometry helpers


def tension_colors(tension: np.ndarray, t_max: float, t_min: float = 0.0) -> np.ndarray:
    """RGB uint8 colours of tensions on a blue (``t_min``) -> grey -> red (``t_max``) ramp; NaN is grey."""
    tension = np.asarray(tension, dtype=float)
    span = t_max - t_min if t_max > t_min else 1.0
    u = np.clip((np.nan_to_num(tension, nan=t_min + 0.5 * span) - t_min) / span, 0.0, 1.0) * 2.0
    lo = u <= 1.0
    w = np.where(lo, u, u - 1.0)[..., None]
    lower = _COOLWARM[0] + w * (_COOLWARM[1] - _COOLWARM[0])
    upper = _COOLWARM[1] + w * (_COOLWARM[2] - _COOLWARM[1])
    c = np.where(lo[..., None], lower, upper)
    return np.round(c).astype(np.uint8)


def _anchor(ep: dict[str, Any]) -> np.ndarray:
    """The anchor (m): the tether's first node, the origin without a tether."""
    return ep["tether_nodes"][0, 0] if ep["tether_nodes"] is not None else np.zeros(3)


def _drum_rotation(rr: Any) -> Any:
    """The rotation that turns a Rerun cylinder's +Z axis onto ``DRUM_AXIS``."""
    z, axis = np.array([0.0, 0.0, 1.0]), np.asarray(DRUM_AXIS, dtype=float) / np.linalg.norm(DRUM_AXIS)
    normal = np.cross(z, axis)
    sin = float(np.linalg.norm(normal))
    if sin < 1e-12:  # along Z already (or against it: a cylinder is symmetric)
        return rr.RotationAxisAngle(axis=[1.0, 0.0, 0.0], radians=0.0)
    return rr.RotationAxisAngle(axis=normal / sin, radians=math.atan2(sin, float(z @ axis)))


def drum_labels(ep: dict[str, Any]) -> list[str]:
    """Per step, the drum's label: paid-out length and pay-out rate (+ pays out), those present."""
    parts = []
    if ep["paid_out_length"] is not None:
        parts.append([f"{v:.2f} m" for v in ep["paid_out_length"]])
    if ep["paid_out_rate"] is not None:
        parts.append([f"{v:+.2f} m/s" for v in ep["paid_out_rate"]])
    return [", ".join(p) for p in zip(*parts)] if parts else ["drum"] * ep["T"]


def arm_tips(arm_length: float) -> np.ndarray:
    """The rotor centres in the body frame (N_ARMS, 3), m: 45 deg apart, arm 0 along X_B."""
    psi = np.arange(N_ARMS) * (2.0 * math.pi / N_ARMS)
    return np.stack([arm_length * np.cos(psi), arm_length * np.sin(psi), np.zeros(N_ARMS)], axis=1)


def grid_spacing(half_extent: float) -> float:
    """Ground grid spacing (m): whole metres, at most about 40 cells across."""
    return max(1.0, float(math.ceil(2 * half_extent / 40)))


def _shade(rgb: np.ndarray, k: int) -> list[int]:
    """Episode ``k``'s variant of a colour: 0 as is, then alternately lighter/darker."""
    if k == 0:
        c = rgb
    elif k % 2:
        c = rgb + (255.0 - rgb) * min(0.25 * ((k + 1) // 2), 0.75)
    else:
        c = rgb * max(1.0 - 0.25 * (k // 2), 0.3)
    return [int(round(v)) for v in c]


def _episode_color(k: int) -> list[int]:
    return [int(v) for v in _EPISODE_COLORS[k % len(_EPISODE_COLORS)]]


def _time_column(rr: Any, t: np.ndarray) -> Any:
    # TimeColumn(duration=float_array) converts with (t * 1e9).astype(timedelta64[ns]), which
    # truncates: 0.58 s becomes 579999999 ns. Round to whole nanoseconds ourselves.
    ns = np.round(t * 1e9).astype(np.int64).astype("timedelta64[ns]")
    return rr.TimeColumn(TIMELINE, duration=ns)


def _trail_strips(rr: Any, position: np.ndarray, max_points: int) -> Any:
    """One growing line strip per frame: every ``s``-th past position plus the current one."""
    T = position.shape[0]
    s = max(1, math.ceil(T / max(2, max_points)))
    k = np.arange(T)
    lengths = k // s + 1 + (k % s != 0)
    idx = np.concatenate([np.arange(0, kk + 1, s) if kk % s == 0 else np.append(np.arange(0, kk + 1, s), kk) for kk in k])
    values = position[idx].astype(np.float32).reshape(-1)
    import pyarrow as pa

    # Built directly as the component's arrow type: list<fixed_size_list<float32, 3>> (a batch
    # given an arrow array of exactly that type is passed through unchanged).
    dtype = rr.components.LineStrip3DBatch([]).as_arrow_array().type

    points = pa.FixedSizeListArray.from_arrays(pa.array(values, type=pa.float32()), type=dtype.value_type)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    return pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), points, type=dtype)


def _scene_half_extent(episodes: Mapping[str, dict[str, Any]]) -> float:
    m = 1.0
    for ep in episodes.values():
        for key in ("position", "tether_nodes", "target"):
            if ep[key] is not None:
                xy = np.abs(np.reshape(ep[key], (-1, 3))[:, :2])
                xy = xy[np.isfinite(xy)]
                if xy.size:
                    m = max(m, float(xy.max()))
    return float(math.ceil(1.2 * m))


def _nanmedian_norm(arrays: list[np.ndarray]) -> float:
    norms = np.concatenate([np.linalg.norm(a, axis=1) for a in arrays]) if arrays else np.array([])
    norms = norms[np.isfinite(norms) & (norms > 0)]
    return float(np.median(norms)) if norms.size else 0.0


# --------------------------------------------------------------------------------------------
# recording


def record_episodes(
    episodes: Mapping[str, Mapping[str, Any]],
    path: str | os.PathLike[str],
    *,
    spawn: bool = False,
    application_id: str = "tmav_gym",
    recording_name: str | None = None,
    thrust_scale: float | None = None,
    wind_scale: float | None = None,
    tension_max: float | None = None,
    trail_points: int = 200,
) -> Path:
    """Write ``episodes`` (name -> episode dict) to ONE ``.rrd`` file at ``path`` and return its path.

    Each episode goes to the entity subtree ``/<name>`` on the ``sim_time`` timeline (duration,
    seconds). Everything temporal is sent with ``send_columns`` (one chunk per entity). The file
    carries a default blueprint: one 3D view per episode beside a grid of time-series plots in
    which all episodes are overlaid.

    ``thrust_scale`` (m/N) and ``wind_scale`` (m per m/s) set the arrow lengths; by default the
    median thrust / wind speed over all episodes is drawn 4 arm lengths long. ``tension_max`` (N)
    is the red end of the tether colour ramp (default: the largest tension in any episode; blue is
    0 N). ``trail_points`` caps the number of vertices in the vehicle trail.

    With ``spawn=True`` the viewer is started on the written file when a ``rerun`` executable and
    a display are available; otherwise a message says how to open the file later.
    """
    rr = _import_rerun()
    import rerun.blueprint as rrb

    if not isinstance(episodes, Mapping):
        raise TypeError(f"episodes must be a dict name -> episode, got {type(episodes).__name__}")
    if not episodes:
        raise ValueError("episodes is empty: pass at least one named episode")
    eps = {name: _normalize_episode(name, ep) for name, ep in episodes.items()}
    names = list(eps)

    path = Path(path)
    if path.exists() and path.is_dir():
        raise IsADirectoryError(f"record_episodes: {path} is a directory, expected a .rrd file path")
    path.parent.mkdir(parents=True, exist_ok=True)

    # Scales shared by all episodes, so that they are comparable side by side.
    arm_ref = max(ep["arm_length"] for ep in eps.values())
    if thrust_scale is None:
        med = _nanmedian_norm([ep["thrust_vector"] for ep in eps.values() if ep["thrust_vector"] is not None])
        thrust_scale = 4.0 * arm_ref / med if med > 0 else 0.1
    if wind_scale is None:
        med = _nanmedian_norm([ep["wind"] for ep in eps.values() if ep["wind"] is not None])
        wind_scale = 4.0 * arm_ref / max(med, 1.0)
    if tension_max is None:
        tension_max = 0.0
        for ep in eps.values():
            for key in ("element_tension", "tether_tension", "anchor_tension", "drum_tension"):
                if ep[key] is not None and np.any(np.isfinite(ep[key])):
                    tension_max = max(tension_max, float(np.nanmax(ep[key])))
        tension_max = tension_max if tension_max > 0 else 1.0
    half_extent = _scene_half_extent(eps)

    blueprint = _blueprint(rrb, eps)
    old_strict = rr.strict_mode()
    rr.set_strict_mode(True)  # raise on bad data instead of logging a warning and dropping it
    try:
        with rr.RecordingStream(application_id, recording_id=uuid.uuid4()) as rec:
            rec.save(path)
            # make_active: a viewer that already has a blueprint for this application id (from an
            # earlier file) would otherwise keep it and ignore a mere default blueprint.
            rec.send_blueprint(blueprint, make_active=True, make_default=True)
            rec.send_recording_name(recording_name or " vs ".join(names))
            for k, (name, ep) in enumerate(eps.items()):
                _log_episode(
                    rr,
                    rec,
                    name,
                    ep,
                    k,
                    thrust_scale=float(thrust_scale),
                    wind_scale=float(wind_scale),
                    tension_max=float(tension_max),
                    half_extent=half_extent,
                    trail_points=int(trail_points),
                )
        # leaving the `with` flushes and finalises the file sink (footer written, file closed)
    finally:
        rr.set_strict_mode(old_strict)

    if spawn:
        _open_viewer(path)
    return path


def log_scene_static(rr: Any, rec: Any, world: str, ep: dict[str, Any], *, color: list[int], half_extent: float) -> None:
    """The parts of the 3D scene under ``world`` that do not move, and the styles of those that do.

    ``ep`` is a normalised episode (``_normalize_episode``); only its constant entries are read
    (a constant target, the anchor, the arm length, which entries are present)."""
    rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    h = half_extent
    rec.log(
        f"{world}/ground",
        rr.Boxes3D(
            centers=[[0.0, 0.0, -0.01]],
            half_sizes=[[h, h, 0.01]],
            colors=[GROUND_COLOR],
            fill_mode=rr.components.FillMode.Solid,
        ),
        static=True,
    )
    spacing = grid_spacing(h)
    ticks = np.arange(-h, h + 0.5 * spacing, spacing)
    grid = [[[x, -h, 0.002], [x, h, 0.002]] for x in ticks] + [[[-h, y, 0.002], [h, y, 0.002]] for y in ticks]
    rec.log(f"{world}/grid", rr.LineStrips3D(grid, colors=[GRID_COLOR], radii=0.004), static=True)

    target = ep["target"]
    if target is not None:
        if target.ndim == 1:
            rec.log(f"{world}/target", rr.Points3D([target]), static=True)
        rec.log(
            f"{world}/target", rr.Points3D.from_fields(colors=[TARGET_COLOR], radii=0.08, labels=["target"]), static=True
        )

    nodes = ep["tether_nodes"]
    if nodes is not None:
        rec.log(
            f"{world}/anchor",
            rr.Points3D([nodes[0, 0]], colors=[ANCHOR_COLOR], radii=0.1, labels=["anchor"]),
            static=True,
        )
        rec.log(f"{world}/tether", rr.LineStrips3D.from_fields(radii=0.012), static=True)
        rec.log(f"{world}/tether/nodes", rr.Points3D.from_fields(radii=0.025, colors=[NODE_COLOR]), static=True)
    if ep["winch"]:
        # the geometry is static; colours and labels change per step (send_scene), so they are not
        # logged here: static data of a component would hide its temporal data
        rec.log(
            f"{world}/drum",
            rr.Cylinders3D(
                lengths=[DRUM_DRAW_WIDTH],
                radii=[DRUM_DRAW_RADIUS],
                centers=[_anchor(ep)],
                rotation_axis_angles=[_drum_rotation(rr)],
                fill_mode=rr.components.FillMode.Solid,
                show_labels=True,
            ),
            static=True,
        )

    arm = ep["arm_length"]
    rec.log(f"{world}/vehicle", rr.TransformAxes3D(axis_length=0.6 * arm), static=True)
    tips = arm_tips(arm)
    rec.log(
        f"{world}/vehicle/arms",
        rr.LineStrips3D([[[0.0, 0.0, 0.0], tip] for tip in tips], colors=ARM_COLORS, radii=0.012),
        static=True,
    )
    rec.log(
        f"{world}/vehicle/rotors",
        rr.Cylinders3D(
            lengths=np.full(N_ARMS, 0.01),
            radii=np.full(N_ARMS, ROTOR_RADIUS * arm),
            centers=tips + [0.0, 0.0, 0.02],
            colors=ROTOR_COLORS,
        ),
        static=True,
    )
    rec.log(
        f"{world}/vehicle/hub",
        rr.Boxes3D(half_sizes=[[0.15 * arm, 0.15 * arm, 0.05 * arm]], colors=[color], fill_mode="Solid"),
        static=True,
    )
    if ep["thrust_vector"] is not None:
        rec.log(f"{world}/thrust", rr.Arrows3D.from_fields(colors=[THRUST_COLOR], radii=0.015), static=True)
    if ep["wind"] is not None:
        rec.log(f"{world}/wind", rr.Arrows3D.from_fields(colors=[WIND_COLOR], radii=0.015), static=True)


def send_scene(
    rr: Any,
    rec: Any,
    world: str,
    ep: dict[str, Any],
    indexes: list[Any],
    *,
    thrust_scale: float,
    wind_scale: float,
    tension_max: float,
) -> None:
    """The moving parts of the 3D scene under ``world`` at the episode's ``T`` steps, one chunk per
    entity on the time columns ``indexes``: a moving target, the tether, the body frame, the arrows."""
    T = ep["T"]
    pos = ep["position"]

    def send(entity: str, columns: Any) -> None:
        rec.send_columns(entity, indexes=indexes, columns=columns, strict=True)

    target = ep["target"]
    if target is not None and target.ndim == 2:
        send(f"{world}/target", rr.Points3D.columns(positions=target))

    nodes = ep["tether_nodes"]
    if nodes is not None:
        n = nodes.shape[1]
        segments = np.stack([nodes[:, :-1], nodes[:, 1:]], axis=2).reshape(T * (n - 1), 2, 3)
        if ep["element_tension"] is not None:
            tension = ep["element_tension"]
        elif ep["tether_tension"] is not None:
            tension = np.repeat(ep["tether_tension"][:, None], n - 1, axis=1)
        else:
            tension = np.full((T, n - 1), np.nan)
        colors = tension_colors(tension.reshape(-1), tension_max)
        send(
            f"{world}/tether",
            rr.LineStrips3D.columns(strips=segments, colors=colors).partition(np.full(T, n - 1)),
        )
        send(f"{world}/tether/nodes", rr.Points3D.columns(positions=nodes.reshape(-1, 3)).partition(np.full(T, n)))

    if ep["winch"]:
        tension = ep["drum_tension"] if ep["drum_tension"] is not None else np.full(T, np.nan)
        colors = tension_colors(tension, tension_max)
        send(f"{world}/drum", rr.Cylinders3D.columns(colors=colors, labels=drum_labels(ep)))

    q_xyzw = ep["quaternion"][:, [1, 2, 3, 0]]  # rerun quaternions are (x, y, z, w)
    send(f"{world}/vehicle", rr.Transform3D.columns(translation=pos, quaternion=q_xyzw))
    if ep["thrust_vector"] is not None:
        send(f"{world}/thrust", rr.Arrows3D.columns(vectors=ep["thrust_vector"] * thrust_scale, origins=pos))
    if ep["wind"] is not None:
        send(f"{world}/wind", rr.Arrows3D.columns(vectors=ep["wind"] * wind_scale, origins=pos))


def _log_episode(
    rr: Any,
    rec: Any,
    name: str,
    ep: dict[str, Any],
    k: int,
    *,
    thrust_scale: float,
    wind_scale: float,
    tension_max: float,
    half_extent: float,
    trail_points: int,
) -> None:
    idx = [_time_column(rr, ep["time"])]
    world = f"/{name}/world"
    plots = f"/{name}/plots"
    color = _episode_color(k)

    def send(entity: str, columns: Any) -> None:
        rec.send_columns(entity, indexes=idx, columns=columns, strict=True)

    log_scene_static(rr, rec, world, ep, color=color, half_extent=half_extent)
    send_scene(rr, rec, world, ep, idx, thrust_scale=thrust_scale, wind_scale=wind_scale, tension_max=tension_max)
    send(f"{world}/trail", rr.LineStrips3D.columns(strips=_trail_strips(rr, ep["position"], trail_points)))
    rec.log(f"{world}/trail", rr.LineStrips3D.from_fields(colors=[color], radii=0.01), static=True)

    # ---- time series -----------------------------------------------------------------------
    def series(key: str, values: np.ndarray, labels: list[str]) -> None:
        values = np.asarray(values, dtype=float)
        send(f"{plots}/{key}", rr.Scalars.columns(scalars=values))
        if len(labels) == 1:
            colors = [color]
        else:
            colors = [_shade(_COMPONENT_COLORS[i % len(_COMPONENT_COLORS)], k) for i in range(len(labels))]
        rec.log(
            f"{plots}/{key}",
            rr.SeriesLines(names=[f"{name} {lab}".rstrip() for lab in labels], colors=colors),
            static=True,
        )

    if ep["position_error"] is not None:
        series("position_error", ep["position_error"], ["x", "y", "z"])
    if ep["rms_error"] is not None:
        series("rms_error", ep["rms_error"], ["rms"])
    tension_cols = [(lab, ep[key]) for lab, key in (("vehicle", "tether_tension"), ("anchor", "anchor_tension"))]
    tension_cols = [(lab, v) for lab, v in tension_cols if v is not None]
    if tension_cols:
        series("tension", np.stack([v for _, v in tension_cols], axis=1), [lab for lab, _ in tension_cols])
    if ep["paid_out_length"] is not None:
        series("paid_out_length", ep["paid_out_length"], ["length"])
    speed_cols = [(lab, ep[key]) for lab, key in (("rate", "paid_out_rate"), ("command", "drum_command"))]
    speed_cols = [(lab, v) for lab, v in speed_cols if v is not None]
    if speed_cols:
        series("drum_speed", np.stack([v for _, v in speed_cols], axis=1), [lab for lab, _ in speed_cols])
    if ep["drum_tension"] is not None:
        # both load cells side by side: the line's pull at the vehicle and at the drum
        cells = [("vehicle", ep["tether_tension"]), ("drum", ep["drum_tension"])]
        cells = [(lab, v) for lab, v in cells if v is not None]
        series("load_cells", np.stack([v for _, v in cells], axis=1), [lab for lab, _ in cells])
    if ep["thrust_vector"] is not None:
        series("thrust", np.linalg.norm(ep["thrust_vector"], axis=1), ["|F|"])
    if ep["tilt"] is not None:
        series("tilt", np.degrees(ep["tilt"]), ["tilt"])
    if ep["wind"] is not None:
        series("wind_speed", np.linalg.norm(ep["wind"], axis=1), ["|w|"])
    if ep["action"] is not None:
        m = ep["action"].shape[1]
        if m == 4 and ep["winch"]:  # the thrust vector and the drum's entry
            labels = ["x", "y", "z", "drum"]
        else:
            labels = ["xyz"[i] if m == 3 else f"a{i}" for i in range(m)]
        series("action", ep["action"], labels)
    if ep["reward"] is not None:
        series("reward", ep["reward"], ["reward"])


def _blueprint(rrb: Any, eps: Mapping[str, dict[str, Any]]) -> Any:
    names = list(eps)
    views3d = [rrb.Spatial3DView(origin=f"/{n}/world", name=f"{n} (3D)") for n in names]
    scene = views3d[0] if len(views3d) == 1 else rrb.Vertical(*views3d)

    present = set()
    for ep in eps.values():
        present.update(k for k in ("position_error", "rms_error", "tilt", "action", "reward") if ep[k] is not None)
        if ep["tether_tension"] is not None or ep["anchor_tension"] is not None:
            present.add("tension")
        if ep["thrust_vector"] is not None:
            present.add("thrust")
        if ep["wind"] is not None:
            present.add("wind_speed")
        if ep["paid_out_length"] is not None:
            present.add("paid_out_length")
        if ep["paid_out_rate"] is not None or ep["drum_command"] is not None:
            present.add("drum_speed")
        if ep["drum_tension"] is not None:
            present.add("load_cells")
    plots = [
        rrb.TimeSeriesView(name=title, contents=[f"/{n}/plots/{key}" for n in names])
        for key, title in _PLOTS.items()
        if key in present
    ]
    parts = [scene]
    if plots:
        parts.append(rrb.Grid(*plots, grid_columns=2))
    layout = rrb.Horizontal(*parts, column_shares=[2, 3]) if len(parts) == 2 else parts[0]
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=TIMELINE), collapse_panels=False)


def viewer_executable() -> str | None:
    """The Rerun viewer's executable, or None when there is none."""
    exe = shutil.which("rerun")
    if exe is None:  # the venv's bin/ is often not on PATH when python is run by its full path
        sibling = Path(sys.executable).with_name("rerun.exe" if os.name == "nt" else "rerun")
        exe = str(sibling) if sibling.exists() else None
    return exe


def has_display() -> bool:
    """Whether a viewer window can open (on Linux: DISPLAY or WAYLAND_DISPLAY is set)."""
    return not sys.platform.startswith("linux") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _open_viewer(path: Path) -> bool:
    """Start the Rerun viewer on ``path`` (detached); print why not when it cannot. Returns success."""
    exe = viewer_executable()
    if exe is None:
        print(f"Rerun viewer not found (no 'rerun' executable); open the file later with: rerun {path}")
        return False
    if not has_display():
        print(f"No display (DISPLAY/WAYLAND_DISPLAY unset), not starting the viewer; open it with: rerun {path}")
        return False
    try:
        subprocess.Popen(
            [exe, str(path)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError as exc:
        print(f"Could not start the Rerun viewer ({exc}); open the file with: rerun {path}")
        return False
    return True


# --------------------------------------------------------------------------------------------
# reading back (headless)


def _reader(path: str | os.PathLike[str]) -> Any:
    _import_rerun()
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {p}")
    try:
        return RrdReader(p)
    except Exception as exc:  # the bindings raise ValueError/OSError/RuntimeError for non-.rrd data
        raise ValueError(f"{p} is not a readable .rrd recording: {exc}") from exc


def read_recording(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Load a ``.rrd`` headless and summarise it.

    Returns ``{"path", "application_id", "recording_id", "blueprints", "episodes", "entities",
    "timelines"}`` where ``entities[entity_path] = {"rows", "static_rows", "components",
    "timelines"}`` (``rows`` counts temporal rows, summed over chunks), ``timelines[name] =
    {"frames", "start", "end"}`` (distinct time points, seconds for duration timelines) and
    ``episodes`` lists the top-level entity names. Raises FileNotFoundError / ValueError.
    """
    import pyarrow as pa

    reader = _reader(path)
    stores = reader.recordings()
    if not stores:
        raise ValueError(f"{path} holds no recording")
    store = stores[0]
    entities: dict[str, dict[str, Any]] = {}
    times: dict[str, list[np.ndarray]] = {}
    try:
        chunks = list(reader.stream(store=store))
    except Exception as exc:
        raise ValueError(f"{path} could not be decoded: {exc}") from exc
    for chunk in chunks:
        ent = entities.setdefault(
            chunk.entity_path, {"rows": 0, "static_rows": 0, "components": set(), "timelines": set()}
        )
        batch = chunk.to_record_batch()
        for field in batch.schema:
            meta = field.metadata or {}
            kind = meta.get(b"rerun:kind")
            if kind == b"data":
                ent["components"].add(meta.get(b"rerun:component", field.name.encode()).decode())
            elif kind == b"index":
                tl = meta.get(b"rerun:index_name", field.name.encode()).decode()
                col = batch.column(field.name)
                if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                    values = col.cast(pa.int64()).to_numpy() / 1e9
                else:
                    values = col.cast(pa.int64()).to_numpy().astype(float)
                times.setdefault(tl, []).append(values)
        if chunk.is_static:
            ent["static_rows"] += chunk.num_rows
        else:
            ent["rows"] += chunk.num_rows
            ent["timelines"].update(chunk.timeline_names)
    for ent in entities.values():
        ent["components"] = sorted(ent["components"])
        ent["timelines"] = sorted(ent["timelines"])
    timelines = {}
    for tl, parts in times.items():
        u = np.unique(np.concatenate(parts))
        timelines[tl] = {"frames": int(u.size), "start": float(u[0]), "end": float(u[-1])}
    episodes = sorted({p.split("/")[1] for p in entities if p.count("/") >= 1 and not p.startswith("/__")})
    return {
        "path": Path(path),
        "application_id": store.application_id,
        "recording_id": store.recording_id,
        "blueprints": len(reader.blueprints()),
        "episodes": episodes,
        "entities": dict(sorted(entities.items())),
        "timelines": timelines,
    }


def read_component(
    path: str | os.PathLike[str], entity: str, component: str, *, timeline: str = TIMELINE
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Times (s) and per-row values of one component (e.g. ``"Scalars:scalars"``) of one entity.

    Rows are sorted by time; static rows get time NaN and come first. Each value is the row's
    component batch as a float array (e.g. shape (k,) for k scalars, (n, 3) for n points).
    """
    import pyarrow as pa

    reader = _reader(path)
    entity = "/" + entity.strip("/")
    t_all: list[np.ndarray] = []
    v_all: list[np.ndarray] = []
    found = False
    for chunk in reader.stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        col_name = None
        for field in batch.schema:
            meta = field.metadata or {}
            if meta.get(b"rerun:kind") == b"data" and meta.get(b"rerun:component", b"").decode() == component:
                col_name = field.name
        if col_name is None:
            continue
        found = True
        if chunk.is_static:
            t = np.full(batch.num_rows, np.nan)
        elif timeline in batch.schema.names:
            t = batch.column(timeline).cast(pa.int64()).to_numpy() / 1e9
        else:
            continue
        t_all.append(t)
        rows = batch.column(col_name).to_pylist()
        v_all.extend(np.array([]) if v is None else np.asarray(v, dtype=float) for v in rows)
    if not found:
        raise KeyError(f"{path}: no component {component!r} on entity {entity!r}")
    t = np.concatenate(t_all)
    order = np.argsort(np.nan_to_num(t, nan=-np.inf), kind="stable")
    return t[order], [v_all[i] for i in order]


if __name__ == "__main__":  # pragma: no cover - a tiny self-timing demo
    from tempfile import TemporaryDirectory

    T, n = 500, 9
    tt = np.arange(T) * 0.02
    p = np.stack([np.cos(tt), np.sin(tt), 5 + 0 * tt], axis=1)
    demo = {
        "time": tt,
        "position": p,
        "quaternion": np.tile([1.0, 0, 0, 0], (T, 1)),
        "target": np.array([1.0, 0, 5]),
        "tether_nodes": np.linspace(0, 1, n)[None, :, None] * p[:, None, :],
        "element_tension": np.ones((T, n - 1)),
    }
    with TemporaryDirectory() as d:
        t0 = _time.perf_counter()
        f = record_episodes({"a": demo, "b": demo}, Path(d) / "demo.rrd")
        print(f"recorded 2 x {T} steps in {_time.perf_counter() - t0:.3f} s -> {f}")
