"""The ``info`` dict of the hover envs, built in one place for the single and the batched envs.

Every function here indexes the last axis (``rec[..., k]``), so the same code gives the single
env's entries (a record of shape (N_REC,)) and the batch's (N, ...) arrays (records (N, N_REC)):
the keys are the same in both by construction.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _kernels as K

__all__ = ["RENDER_MODES", "check_render_mode", "info_row", "reset_info", "step_info"]

RENDER_MODES = ("human", "rgb_array")


def check_render_mode(render_mode: Any) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"TetheredHover: keyword 'render_mode' must be None or one of {RENDER_MODES}, got {render_mode!r}")
    return render_mode


def render_fps(ctrl_dt: float) -> float | int:
    """Frames per second of one frame per control step (an int when it is one, as most clients expect)."""
    fps = 1.0 / ctrl_dt
    return int(round(fps)) if abs(fps - round(fps)) < 1e-9 * fps else fps


def _readers(rec: np.ndarray):
    """Entry k of the record(s) as a value and as a flag (!= 0): for one env (a record (N_REC,)) Python
    floats and bools (a numpy scalar per key cost microseconds a step), for a batch (N,) arrays."""
    if rec.ndim == 1:
        v = rec.tolist()
        return v.__getitem__, lambda k: v[k] != 0.0
    return (lambda k: rec[..., k]), (lambda k: rec[..., k] != 0.0)


def reset_info(tethered: bool, rec: np.ndarray, nodes: np.ndarray, time: Any, target: np.ndarray,
               winch: bool = False, readers=None) -> dict[str, Any]:
    """The keys of every info: the state and its readouts after a reset or a step.

    ``tether_nodes`` is (..., n, 3), anchor first; in free flight there is no tether and it is an
    empty (..., 0, 3) array (a fixed shape, so that steps stack). With a winch also
    ``paid_out_length`` (m), ``paid_out_rate`` (m/s), ``drum_command`` (m/s, the step's drum speed
    command; 0 at reset) and ``drum_tension`` (N, the winch's load cell: ``anchor_tension``).
    ``readers``: ``_readers(rec)``, when the caller has them already."""
    if not tethered:
        nodes = np.zeros(nodes.shape[:-2] + (0, 3))
    value, flag = _readers(rec) if readers is None else readers
    info = {
        "time": time,
        "position": rec[..., K.R_POS:K.R_POS + 3],
        "velocity": rec[..., K.R_VEL:K.R_VEL + 3],
        "quaternion": rec[..., K.R_QUAT:K.R_QUAT + 4],
        "angular_velocity": rec[..., K.R_OMEGA:K.R_OMEGA + 3],
        "target": target.copy(),
        "position_error": rec[..., K.R_ERR:K.R_ERR + 3],
        "rms_error": value(K.R_RMS),
        "tilt": value(K.R_TILT),
        "tether_tension": value(K.R_TENSION),
        "anchor_tension": value(K.R_ANCHOR),
        "tether_force": rec[..., K.R_FORCE:K.R_FORCE + 3],
        "tether_nodes": nodes,
        "wind": rec[..., K.R_WIND:K.R_WIND + 3],
        "thrust_vector": rec[..., K.R_THRUST:K.R_THRUST + 3],
        "crashed": flag(K.R_CRASHED),
        "out_of_bounds": flag(K.R_OUT_OF_BOUNDS),
        "nonfinite": flag(K.R_NONFINITE),
    }
    if winch:
        info["paid_out_length"] = value(K.R_LENGTH)
        info["paid_out_rate"] = value(K.R_LENGTH_RATE)
        info["drum_command"] = value(K.R_DRUM_CMD)
        info["drum_tension"] = value(K.R_ANCHOR)
    return info


def step_info(tethered: bool, rec: np.ndarray, nodes: np.ndarray, time: Any, target: np.ndarray, action: np.ndarray,
              episode_rms_error: Any, episode_return: Any, episode_length: Any, winch: bool = False) -> dict[str, Any]:
    """``reset_info`` plus what a step adds: the clipped action, the reward terms and the episode's
    running figures (over its steps so far; on the step that ends it, the whole episode's, also
    when a wrapper such as ``TimeLimit`` cuts it)."""
    readers = _readers(rec)
    info = reset_info(tethered, rec, nodes, time, target, winch, readers)
    info["action"] = action
    value = readers[0]
    info["reward_rms"] = value(K.R_REW_RMS)
    info["reward_action_rate"] = value(K.R_REW_RATE)
    info["reward_tilt"] = value(K.R_REW_TILT)
    info["reward_termination"] = value(K.R_REW_TERM)
    info["episode_rms_error"] = episode_rms_error
    info["episode_return"] = episode_return
    info["episode_length"] = episode_length
    return info


def info_row(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s entries of a batched info (the masks ``_key`` left out)."""
    return {k: v[i] for k, v in info.items() if not k.startswith("_")}
