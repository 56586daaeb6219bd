"""``tmav replay``: play one episode per policy on the same wind and seed, write ONE Rerun ``.rrd``.

    tmav replay                                   # paper's controller (+ agents/policies/residual_<config>)
    tmav replay --policy paper --policy paper+I+FF --wind paper-7 --seed 3
    tmav replay --config free --wind random --png out/replay/free.png --spawn
    tmav replay --task winch_takeoff --policy paper+I+FF+tension --policy paper+I+FF+tension+ramp --png takeoff.png
    python agents/replay.py --policy agents/policies/residual_tethered --seconds 5
    tmav replay --policy paper --policy paper+I+FF --png docs/replay_plots.png --screenshot docs/replay.png

Every policy plays the same episode (``vec.seed(seed)``: same start, same wind) in a one-env
``TetheredHoverSB3VecEnv`` with the env keywords the policy needs (its action mode, ...). The
episode is the env's default one in the wind ``--wind``, or with ``--task`` one of the registered
tasks' (its start, wind, length: what ``tmav evaluate`` plays for that policy, the fixed tether's
version for a policy that does not drive a winch), ``--wind`` then overriding the task's wind. The
frames are the state after reset (t = 0) and after each control step up to and including the
first done (the terminal step's info, never the auto-reset that follows it), so an episode of
``n`` steps gives ``n + 1`` frames on the ``sim_time`` timeline (501 for the default 10 s).

The episodes go side by side into one recording (``tmav_gym.replay.record_episodes``), entity
subtree ``/<policy name>`` each ("paper+I+FF" becomes ``/paper_I_FF``). Headless by default: it
writes ``out/replay/<config>_<wind or task>_seed<seed>.rrd`` and says how to open it; ``--spawn`` starts
the viewer where one is installed; ``--png FILE`` draws the same episodes with matplotlib (a 3D
scene and the time series) for readers without a viewer; ``--screenshot FILE`` renders the
recording in the real viewer, headless (``docs/replay.png``; needs a GPU or Mesa's
lavapipe Vulkan driver).

Per-element tether tensions (tether colouring) are the axial law of eqs 8-10 on the true state
(nodes and their velocities); at the terminal step the env has already reset its state, so they
come from the recorded nodes with the elongation rate from the previous frame. A winch policy
(``paper+I+FF+tension``, ...) plays a winch env: the elements' rest length is then the paid-out
length, and the recording adds the drum and the winch plots (``tmav_gym.replay``).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tmav_gym import TASKS, WINCH_TASKS

try:
    from agents.evaluate import EPISODE_KEYS, task_episode
    from agents.policy import USER_ERRORS, load_policy
except ImportError:  # run as a script: python agents/replay.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from agents.evaluate import EPISODE_KEYS, task_episode
    from agents.policy import USER_ERRORS, load_policy

SHIPPED = Path(__file__).resolve().parent / "policies"
DEFAULT_OUT = Path("out/replay")
CONFIGS = ("tethered", "free")
REPLAY_TASKS = (*TASKS, *WINCH_TASKS)  # what --task names: the registered tasks' episodes
TIMELINE = "sim_time"

__all__ = [
    "Played",
    "ScreenshotError",
    "cli",
    "default_policies",
    "entity_name",
    "output_path",
    "play",
    "play_all",
    "plot_episodes",
    "record",
    "screenshot",
]

# info keys copied into the episode (the rest of last_info, e.g. velocity or reward terms, is not drawn)
_FRAME_KEYS = (
    "time",
    "position",
    "quaternion",
    "tether_nodes",
    "tether_tension",
    "anchor_tension",
    "thrust_vector",
    "wind",
    "position_error",
    "rms_error",
    "tilt",
    # a winch policy's env (winch=True) only: the drum at the anchor and the winch plots
    "paid_out_length",
    "paid_out_rate",
    "drum_command",
    "drum_tension",
)


@dataclass
class Played:
    """One policy's episode: ``episode`` is the ``EpisodeBuffer`` dict (n_steps + 1 frames)."""

    name: str
    spec: str
    episode: dict[str, Any]
    n_steps: int
    truncated: bool
    episode_rms_error: float
    end_reason: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------------------------
# playing


def entity_name(name: str, taken: Sequence[str] = ()) -> str:
    """A valid, unused Rerun entity-path part for a policy name ("paper+I+FF" -> "paper_I_FF")."""
    base = re.sub(r"[^A-Za-z0-9_.\-]+", "_", str(name)).strip("_") or "policy"
    out, k = base, 2
    while out in taken:
        out, k = f"{base}-{k}", k + 1
    return out


def default_policies(config: str) -> list[str]:
    """``paper`` plus the shipped ``agents/policies/residual_<config>`` when it exists."""
    specs = ["paper"]
    shipped = SHIPPED / f"residual_{config}"
    if (shipped / "record.json").exists():
        specs.append(str(shipped))
    return specs


def _parse_wind(wind: Any) -> Any:
    if isinstance(wind, str) and re.fullmatch(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", wind.strip()):
        return float(wind)
    return wind


def _with_length(p: np.ndarray, length: float | None) -> np.ndarray:
    """``p`` with the tether's unstretched length set to a winch's paid-out ``length`` (m); as is for None."""
    if length is None:
        return p
    from tmav_gym.physics.params import P_TETHER_LENGTH

    p = p.copy()
    p[P_TETHER_LENGTH] = float(length)
    return p


def _element_tension(state: np.ndarray, p: np.ndarray, n: int, winch: bool = False) -> np.ndarray:
    """Axial force of every element (N, >= 0) on a true state, as the simulator computes it (with a
    winch, against the paid-out length of the state's drum rows)."""
    from tmav_gym.physics.params import D_LENGTH, drum_row
    from tmav_gym.physics.tether import tether_arrays
    from tmav_gym.physics.tether import element_geometry, tether_tension

    state = np.ascontiguousarray(state, dtype=np.float64)
    nodes, vel = tether_arrays(state, n)
    _, length, rate = element_geometry(nodes, vel)
    paid_out = float(state[drum_row(n) + D_LENGTH]) if winch else None
    return np.maximum(tether_tension(length, rate, _with_length(p, paid_out)), 0.0)


def _element_tension_from_nodes(nodes: np.ndarray, prev_nodes: np.ndarray | None, dt: float, p: np.ndarray,
                                paid_out: float | None = None) -> np.ndarray:
    """The same law from node positions only: the elongation rate by a backward difference of the
    element lengths (closer to the true rate than differenced node velocities); ``paid_out`` (m):
    a winch's paid-out length, the elements' rest length."""
    from tmav_gym.physics.tether import tether_tension

    p = _with_length(p, paid_out)
    length = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
    rate = np.zeros_like(length)
    if prev_nodes is not None and dt > 0:
        rate = (length - np.linalg.norm(np.diff(prev_nodes, axis=0), axis=1)) / dt
    return np.maximum(tether_tension(length, rate, p), 0.0)


def play(spec: str, *, config: str = "tethered", wind: Any = None, seed: int = 0,
         seconds: float | None = None, policy: Any = None, task: str | None = None) -> Played:
    """Play one episode of policy ``spec`` (``paper``, ``paper+I+FF`` or a saved PPO directory).

    ``task``: a registered task's episode (``agents.evaluate.task_episode``) instead of the default
    one; ``wind`` None: the task's wind, or ``paper-9`` without a task. Raises FileNotFoundError for
    a path that is not a saved policy and ValueError for bad env keywords (wind, seconds), a task
    the policy cannot play, or a policy whose layout does not fit the env.
    """
    from tmav_gym.envs import TetheredHoverSB3VecEnv
    from tmav_gym.physics.params import P_ARM
    from tmav_gym.replay import EpisodeBuffer

    if config not in CONFIGS:
        raise ValueError(f"config must be one of {CONFIGS}, got {config!r}")
    policy = load_policy(spec) if policy is None else policy
    record = getattr(policy, "record", None)
    if record is not None and bool(record.get("tethered", True)) != (config == "tethered"):
        trained = "tethered" if record.get("tethered", True) else "free"
        print(f"tmav replay: note: policy {policy.name!r} was trained {trained}, replayed {config}", file=sys.stderr)
    kwargs = dict(policy.env_kwargs)
    if task is not None:  # as tmav evaluate plays a task: the policy keeps none of its training episodes' keywords
        kwargs = {k: v for k, v in kwargs.items() if k not in EPISODE_KEYS}
    kwargs.update(_task_keywords(policy, task, config))
    kwargs["tethered"] = config == "tethered"
    if wind is not None or task is None:
        kwargs["wind"] = _parse_wind("paper-9" if wind is None else wind)
    if seconds is not None:
        kwargs["episode_seconds"] = float(seconds)
    vec = TetheredHoverSB3VecEnv(num_envs=1, **kwargs)
    s = vec.settings
    tethered = bool(s.cfg.tethered)
    vec.seed(int(seed))
    policy.start(vec)
    obs = vec.reset()
    target = np.array(vec.targets[0], dtype=float)
    buf = EpisodeBuffer(arm_length=float(s.p[P_ARM]))

    def frame(element: np.ndarray | None) -> dict[str, Any]:
        info = vec.last_info
        out = {k: info[k][0] for k in _FRAME_KEYS if k in info}
        out["target"] = target
        if tethered:
            out["element_tension"] = element
        else:  # free flight: no tether, no (zero) tension plots
            for k in ("tether_nodes", "tether_tension", "anchor_tension"):
                out.pop(k, None)
        return out

    winch = bool(s.winch)
    buf.append(frame(_element_tension(vec.states[0], s.p, s.n, winch) if tethered else None))
    prev_nodes = np.array(vec.last_info["tether_nodes"][0]) if tethered else None
    dones = None
    steps = 0
    while True:
        actions = np.asarray(policy.act(vec, obs, dones))
        obs, rewards, dones, infos = vec.step(actions)
        steps += 1
        done = bool(dones[0])
        element = None
        if tethered:
            nodes = vec.last_info["tether_nodes"][0]
            if done:  # vec.states already holds the next episode's start
                paid_out = float(vec.last_info["paid_out_length"][0]) if winch else None
                element = _element_tension_from_nodes(nodes, prev_nodes, s.ctrl_dt, s.p, paid_out)
            else:
                element = _element_tension(vec.states[0], s.p, s.n, winch)
            prev_nodes = np.array(nodes)
        # the env clips the action to [-1, 1] (the single env's info["action"])
        buf.append(frame(element), action=np.clip(np.asarray(actions[0], dtype=float), -1.0, 1.0),
                   reward=float(rewards[0]))
        if done:
            info = infos[0]
            break
    truncated = bool(info.get("TimeLimit.truncated", False))
    reason = "time limit"
    for flag in ("crashed", "out_of_bounds", "nonfinite"):
        if info.get(flag):
            reason = flag.replace("_", " ")
    return Played(name=policy.name, spec=str(spec), episode=buf.episode(), n_steps=steps, truncated=truncated,
                  episode_rms_error=float(info.get("episode_rms_error", math.nan)), end_reason=reason,
                  env_kwargs=kwargs)


def _task_keywords(policy: Any, task: str | None, config: str) -> dict[str, Any]:
    """The episode keywords of ``task`` for ``policy`` (none without a task)."""
    if task is None:
        return {}
    if task not in REPLAY_TASKS:
        raise ValueError(f"task must be one of {', '.join(REPLAY_TASKS)}, got {task!r}")
    if task in WINCH_TASKS and config != "tethered":
        raise ValueError(f"task {task!r} is a winch task: tethered only")
    keywords = task_episode(policy, task)
    if keywords is None:
        why = "it drives the drum, and this task has none" if policy.env_kwargs.get("winch") else \
            "its targets are beyond the fixed tether's reach"
        raise ValueError(f"policy {policy.name!r} cannot play task {task!r}: {why}")
    return dict(keywords)


def episode_label(wind: Any, task: str | None) -> str:
    """What the episode is, for file names and titles: the wind, the task, or both."""
    if task is None:
        return str("paper-9" if wind is None else wind)
    return task if wind is None else f"{task}_{wind}"


def play_all(specs: Sequence[str], *, config: str = "tethered", wind: Any = None, seed: int = 0,
             seconds: float | None = None, task: str | None = None) -> dict[str, Played]:
    """:func:`play` for each spec, keyed by a unique entity name (see :func:`entity_name`)."""
    played: dict[str, Played] = {}
    for spec in specs:
        pl = play(spec, config=config, wind=wind, seed=seed, seconds=seconds, task=task)
        pl.name = entity_name(pl.name, list(played))
        played[pl.name] = pl
    return played


# --------------------------------------------------------------------------------------------
# recording


def _default_file(config: str, wind: Any, seed: int) -> str:
    w = re.sub(r"[^A-Za-z0-9_.\-]+", "_", str(wind)).strip("_") or "wind"
    return f"{config}_{w}_seed{seed}.rrd"


def output_path(out: str | Path, config: str, wind: Any, seed: int) -> Path:
    """``out`` itself when it ends in ``.rrd``, else ``out/<config>_<wind>_seed<seed>.rrd``."""
    out = Path(out)
    return out if out.suffix == ".rrd" else out / _default_file(config, wind, seed)


def record(policies: Sequence[str] | None = None, *, config: str = "tethered", wind: Any = None, seed: int = 0,
           out: str | Path = DEFAULT_OUT, spawn: bool = False, seconds: float | None = None,
           png: str | Path | None = None, screenshot_png: str | Path | None = None, verbose: bool = False,
           task: str | None = None) -> Path:
    """Play ``policies`` (default :func:`default_policies`) on one wind/seed (or a ``task``'s episode,
    :func:`play`) and write one ``.rrd``.

    ``out`` is a directory (the file is ``<config>_<wind or task>_seed<seed>.rrd`` in it) or a path ending
    in ``.rrd``. ``png`` also writes the matplotlib figure, ``screenshot_png`` a picture of the
    recording in the real viewer (:func:`screenshot`; ScreenshotError when it cannot render).
    Returns the ``.rrd`` path.
    """
    from tmav_gym import replay as rp

    rp._import_rerun()  # fail before playing anything when rerun-sdk is missing
    specs = list(policies) if policies else default_policies(config)
    label = episode_label(wind, task)
    path = output_path(out, config, label, seed)

    t0 = time.perf_counter()
    played = play_all(specs, config=config, wind=wind, seed=seed, seconds=seconds, task=task)
    t_play = time.perf_counter() - t0
    if verbose:
        for name, pl in played.items():
            print(f"  {name:<22} {pl.n_steps:4d} steps ({pl.end_reason}), episode RMS error {pl.episode_rms_error:.4f} m")
    t1 = time.perf_counter()
    episodes = {n: p.episode for n, p in played.items()}
    rp.record_episodes(episodes, path, spawn=spawn, tension_max=tension_scale(episodes),
                       recording_name=f"{config}, {label}, seed {seed}: {' vs '.join(played)}")
    t_rec = time.perf_counter() - t1
    if verbose:
        print(f"  played in {t_play:.2f} s, recorded in {t_rec:.2f} s")
    if png is not None:
        plot_episodes(episodes, png,
                      title=f"{config}, {label}, seed {seed}")
    if screenshot_png is not None:
        first = next(iter(episodes.values()))
        screenshot(path, screenshot_png, target=np.asarray(first["target"]).reshape(-1, 3)[0],
                   tension_max=1.6 * tension_scale(episodes))
    return path


# --------------------------------------------------------------------------------------------
# matplotlib figure


def tension_scale(episodes: dict[str, dict[str, Any]]) -> float:
    """Red end of the tether colour ramp (N): the 99th percentile of all tensions, so that a
    start-up spike does not wash out the rest of the episode (larger values saturate red)."""
    values = []
    for ep in episodes.values():
        for k in ("element_tension", "tether_tension", "anchor_tension"):
            v = ep.get(k)
            if v is not None:
                v = np.asarray(v, dtype=float).reshape(-1)
                values.append(v[np.isfinite(v)])
    v = np.concatenate(values) if values else np.array([])
    top = float(np.percentile(v, 99)) if v.size else 0.0
    return top if top > 0 else 1.0


def _set_equal_3d(ax, lo: np.ndarray, hi: np.ndarray, *, floor: float | None = None, pad: float = 1.2,
                  min_half: float = 0.05, cube: bool = True, zoom: float = 1.0) -> None:
    """Equal scale on the three axes around the box [lo, hi]; ``cube=False`` keeps each axis's
    own range (a tall narrow box for a tether hanging from 10 m)."""
    centre = 0.5 * (lo + hi)
    half = np.maximum(0.5 * pad * (hi - lo), min_half)
    if cube:
        half[:] = half.max()
    else:
        half[:2] = half[:2].max()
    low, high = centre - half, centre + half
    if floor is not None and low[2] < floor:
        high[2] += floor - low[2]
        low[2] = floor
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    ax.set_box_aspect(tuple(high - low), zoom=zoom)
    ax.set_xlabel("x (m)", fontsize=9)
    ax.set_ylabel("y (m)", fontsize=9)
    ax.set_zlabel("z (m)", fontsize=9)


def plot_episodes(episodes: dict[str, dict[str, Any]], path: str | Path, *, title: str = "", instants: int = 5) -> Path:
    """A PNG of the episodes (matplotlib, Agg): the 3D scene (vehicle trails, the tether through
    its nodes at ``instants`` instants coloured by tension, anchor, target), a zoom on the trails
    around the target, and the time series overlaid per policy: position error x/y/z, eq 26 error,
    tether tension at the vehicle, thrust magnitude; with a winch episode a third column: paid-out
    length, pay-out rate and the drum's load cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import colors as mcolors
    from matplotlib.cm import ScalarMappable
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    path = Path(path)
    names = list(episodes)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    norm = mcolors.Normalize(0.0, tension_scale(episodes))
    cmap = plt.get_cmap("coolwarm")
    target = next((np.asarray(ep["target"], dtype=float).reshape(-1, 3)[0]
                   for ep in episodes.values() if ep.get("target") is not None), None)

    winch = any(ep.get("paid_out_length") is not None for ep in episodes.values())
    fig = plt.figure(figsize=(16, 9), dpi=100)
    gs = fig.add_gridspec(3, 3 if winch else 2, hspace=0.45, wspace=0.25 if winch else 0.2, left=0.565, right=0.985,
                          top=0.91, bottom=0.07)
    # 3D axes are drawn in a square; the tall scene box is zoomed to fill the column's height
    scene = fig.add_axes((0.0, 0.15, 0.22, 0.76), projection="3d")
    zoom = fig.add_axes((0.195, 0.1, 0.32, 0.8), projection="3d")
    any_tether = False
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    zlo, zhi = np.full(3, np.inf), np.full(3, -np.inf)
    for k, (name, ep) in enumerate(episodes.items()):
        c = colors[k % len(colors)]
        pos = np.asarray(ep["position"], dtype=float)
        lo, hi = np.minimum(lo, pos.min(0)), np.maximum(hi, pos.max(0))
        zlo, zhi = np.minimum(zlo, pos.min(0)), np.maximum(zhi, pos.max(0))
        for ax in (scene, zoom):
            ax.plot(pos[:, 0], pos[:, 1], pos[:, 2], color=c, lw=1.6 if ax is zoom else 2.2, label=name)
            ax.scatter(*pos[0], color=c, s=18, marker="o", alpha=0.6)
            ax.scatter(*pos[-1], color=c, s=45, marker="o", edgecolor="k", zorder=5)
        nodes = ep.get("tether_nodes")
        if nodes is None:
            continue
        any_tether = True
        nodes = np.asarray(nodes, dtype=float)
        flat = nodes.reshape(-1, 3)
        lo, hi = np.minimum(lo, flat.min(0)), np.maximum(hi, flat.max(0))
        tension = ep.get("element_tension")
        if tension is None and ep.get("tether_tension") is not None:
            tension = np.repeat(np.asarray(ep["tether_tension"])[:, None], nodes.shape[1] - 1, axis=1)
        idx = np.unique(np.linspace(0, len(nodes) - 1, instants).round().astype(int))
        for j, i in enumerate(idx):
            seg = np.stack([nodes[i, :-1], nodes[i, 1:]], axis=1)
            col = cmap(norm(np.nan_to_num(np.asarray(tension[i]), nan=0.0))) if tension is not None else "0.4"
            alpha = 0.3 + 0.7 * (j + 1) / len(idx)
            scene.add_collection3d(Line3DCollection(seg, colors=col, linewidths=2.0, alpha=alpha))
            scene.scatter(nodes[i, 1:-1, 0], nodes[i, 1:-1, 1], nodes[i, 1:-1, 2], color="0.3", s=5, alpha=alpha)
        scene.scatter(*nodes[0, 0], color="k", s=50, marker="s", label="anchor" if k == 0 else None)
    if target is not None:
        for ax in (scene, zoom):
            ax.scatter(*target, color="tab:green", s=140, marker="*", label="target", zorder=6)
        lo, hi = np.minimum(lo, target), np.maximum(hi, target)
        zlo, zhi = np.minimum(zlo, target), np.maximum(zhi, target)
    if not any_tether:
        lo[2] = min(lo[2], 0.0)
    _set_equal_3d(scene, lo, hi, floor=0.0, pad=1.15, min_half=1.0, cube=False)
    box = np.asarray(scene.get_box_aspect(), dtype=float)
    scene.set_box_aspect(tuple(box), zoom=float(np.clip(0.55 * box[2] / box[0], 1.0, 1.8)))
    _set_equal_3d(zoom, zlo, zhi, pad=1.2, zoom=0.95)
    for ax in (scene, zoom):
        ax.patch.set_alpha(0.0)
        ax.view_init(elev=16, azim=-60)
        ax.tick_params(labelsize=8)
    from matplotlib.ticker import MaxNLocator

    scene.xaxis.set_major_locator(MaxNLocator(3))
    scene.yaxis.set_major_locator(MaxNLocator(3))
    for artist in [*scene.lines, *scene.collections]:
        artist.set_clip_on(False)  # the zoomed tall box overflows the square 3D axes
    fig.text(0.11, 0.955, f"scene: tether at {instants} instants (colour = tension)" if any_tether else "scene",
             ha="center", va="top", fontsize=10)
    zoom.set_title("vehicle trails around the target\n(dot: start, ringed: end)", fontsize=10)
    zoom.legend(loc="upper left", fontsize=8)
    if any_tether:
        cax = fig.add_axes((0.26, 0.07, 0.2, 0.014))
        cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, orientation="horizontal")
        cb.set_label("tether tension in the scene (N)", fontsize=9)
        cb.ax.tick_params(labelsize=8)

    def err(i):
        return lambda ep: None if ep.get("position_error") is None else np.asarray(ep["position_error"])[:, i]

    panels = [
        ("position error x (m)", err(0)),
        ("position error y (m)", err(1)),
        ("position error z (m)", err(2)),
        ("RMS error, eq. 26 (m)", lambda ep: ep.get("rms_error")),
        ("tether tension at the vehicle (N)", lambda ep: ep.get("tether_tension")),
        ("thrust |F| (N)", lambda ep: None if ep.get("thrust_vector") is None
         else np.linalg.norm(ep["thrust_vector"], axis=1)),
    ]
    if winch:
        panels += [("paid-out length (m)", lambda ep: ep.get("paid_out_length")),
                   ("pay-out rate (m/s)", lambda ep: ep.get("paid_out_rate")),
                   ("drum load cell (N)", lambda ep: ep.get("drum_tension"))]
    for j, (label, get) in enumerate(panels):
        ax = fig.add_subplot(gs[j % 3, j // 3])
        drawn = False
        for k, (name, ep) in enumerate(episodes.items()):
            v = get(ep)
            if v is None:
                continue
            t = np.asarray(ep["time"], dtype=float)
            v = np.asarray(v, dtype=float)
            if label.startswith("thrust"):  # no command yet at reset (zeros): leave t = 0 out
                t, v = t[1:], v[1:]
            ax.plot(t, v, color=colors[k % len(colors)], lw=1.3, label=name)
            drawn = True
        if not drawn:
            why = "fixed tether (no winch)" if j >= 6 else "no tether (free flight)"
            ax.text(0.5, 0.5, why, ha="center", va="center", transform=ax.transAxes, color="0.4")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        if j % 3 == 2:
            ax.set_xlabel("time (s)", fontsize=9)
        if j == 0:
            ax.legend(fontsize=8)
    fig.suptitle(title or " vs ".join(names), fontsize=13)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# screenshot of the real viewer (headless)


class ScreenshotError(RuntimeError):
    """The headless viewer could not render the picture (no graphics adapter, no executable, ...)."""


def _rerun_executable() -> str | None:
    import shutil

    exe = shutil.which("rerun")
    if exe is None:  # the venv's bin/ is often not on PATH when python is run by its full path
        sibling = Path(sys.executable).with_name("rerun")
        exe = str(sibling) if sibling.exists() else None
    return exe


def _stop_group(proc: Any) -> None:
    """Stop a viewer started with ``start_new_session=True``: its whole process group (the
    ``rerun`` wrapper script and the viewer binary it runs), TERM then KILL."""
    import os
    import signal
    import subprocess

    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(5)
            # the wrapper is gone; give the binary (same group) a moment, then make sure
            time.sleep(0.2)
            os.killpg(proc.pid, 0)
        except subprocess.TimeoutExpired:
            continue
        except ProcessLookupError:
            break


def screenshot_blueprint(names: Sequence[str], plots: Sequence[str], *, eye: Sequence[float], look: Sequence[float],
                         tension_max: float | None = None) -> Any:
    """A blueprint for a picture: 3D views side by side (camera at ``eye`` looking at ``look``),
    a 2-column grid of the plots overlaying all episodes, side panels collapsed."""
    import rerun.blueprint as rrb

    titles = {"position_error": "Position error (m)", "rms_error": "RMS error, eq. 26 (m)",
              "tension": "Tether tension (N)", "thrust": "Thrust |F| (N)", "tilt": "Tilt (deg)",
              "wind_speed": "Wind speed (m/s)"}
    views3d = [rrb.Spatial3DView(origin=f"/{n}/world", name=f"{n} (3D)",
                                 eye_controls=rrb.EyeControls3D(position=list(eye), look_target=list(look),
                                                                eye_up=[0.0, 0.0, 1.0]))
               for n in names]
    views = []
    for key in plots:
        extra = {}
        if key == "tension" and tension_max:
            extra["axis_y"] = rrb.ScalarAxis(range=(0.0, float(tension_max)))
        views.append(rrb.TimeSeriesView(name=titles.get(key, key), contents=[f"/{n}/plots/{key}" for n in names], **extra))
    scene = rrb.Horizontal(*views3d) if len(views3d) <= 3 else rrb.Grid(*views3d)
    layout = rrb.Horizontal(scene, rrb.Grid(*views, grid_columns=2), column_shares=[3, 2]) if views else scene
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline="sim_time", play_state="paused"))


def screenshot(rrd: str | Path, png: str | Path, *, at: float | None = None, size: tuple[int, int] = (1600, 900),
               eye: Sequence[float] | None = None, look: Sequence[float] | None = None,
               target: Sequence[float] = (0.0, 0.0, 10.0), tension_max: float | None = None,
               timeout: float = 60.0) -> Path:
    """Render ``rrd`` in the real Rerun viewer, headless, and save a ``size`` PNG at time ``at`` (s;
    default 65 % of the episode). Needs a graphics adapter the viewer can use without a display:
    a GPU or Mesa's lavapipe (``apt-get install mesa-vulkan-drivers``); ``WGPU_BACKEND`` defaults
    to ``vulkan``. The viewer listens on a free loopback port and is stopped afterwards.
    Raises :class:`ScreenshotError` (with the viewer's log) when it cannot render.
    """
    import os
    import socket
    import subprocess
    import tempfile

    from tmav_gym.replay import read_recording

    rrd, png = Path(rrd), Path(png)
    exe = _rerun_executable()
    if exe is None:
        raise ScreenshotError("no 'rerun' executable (pip install rerun-sdk)")
    from rerun.experimental import ViewerClient

    info = read_recording(rrd)
    names = info["episodes"]
    plots = [k for k in ("position_error", "rms_error", "tension", "thrust", "tilt", "wind_speed")
             if any(f"/{n}/plots/{k}" in info["entities"] for n in names)]
    tl = info["timelines"]["sim_time"]
    at = tl["start"] + 0.65 * (tl["end"] - tl["start"]) if at is None else float(at)
    t = np.asarray(target, dtype=float)
    look = (t[0], t[1], 0.7 * t[2]) if look is None else look
    eye = tuple(np.asarray(look) + np.array([6.0, -8.0, 4.0]) * max(t[2], 1.0) / 10.0) if eye is None else eye
    blueprint = screenshot_blueprint(names, plots, eye=eye, look=look, tension_max=tension_max)

    with tempfile.TemporaryDirectory(prefix="tmav_shot_") as tmp:
        rbl = Path(tmp) / "screenshot.rbl"
        blueprint.save(info["application_id"], rbl)
        raw = Path(tmp) / "raw.png"
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = sock.getsockname()[1]
        env = dict(os.environ)
        env.setdefault("WGPU_BACKEND", "vulkan")
        env.setdefault("RUST_BACKTRACE", "0")
        log_path = Path(tmp) / "viewer.log"
        with log_path.open("w") as log:
            proc = subprocess.Popen(
                [exe, "--headless", "--bind", "127.0.0.1", "--port", str(port), "--window-size", f"{size[0]}x{size[1]}",
                 "--hide-welcome-screen", str(rrd), str(rbl)],
                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                start_new_session=True)  # its own process group: the `rerun` wrapper starts the binary as a child

        def fail(why: str) -> ScreenshotError:
            tail = "\n".join(re.sub(r"\x1b\[[0-9;]*m", "", log_path.read_text(errors="replace")).splitlines()[-8:])
            return ScreenshotError(f"the headless Rerun viewer could not render {rrd}: {why}\n{tail}")

        try:
            t0 = time.monotonic()
            state = None
            while time.monotonic() - t0 < timeout:
                if proc.poll() is not None:
                    raise fail(f"it exited with code {proc.returncode}")
                try:
                    client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                    state = client.get_state()
                    if state.recordings:
                        break
                except Exception:  # not listening yet
                    pass
                time.sleep(0.3)
            else:
                raise fail(f"no recording loaded within {timeout:.0f} s")
            rec = state.recordings[0]
            client.set_location(rec.location)
            client.set_time(TIMELINE, duration=at, play_state="paused", recording=rec.store_id)
            time.sleep(6.0)  # let the plots settle and the start-up notifications fade
            client.save_screenshot(str(raw))
            if not raw.exists():
                raise fail("no screenshot was written")
        finally:
            _stop_group(proc)
        from PIL import Image

        png.parent.mkdir(parents=True, exist_ok=True)
        with Image.open(raw) as im:
            im = im.convert("RGB")
            if im.size != tuple(size):  # the viewer renders at its pixels-per-point (2x here)
                im = im.resize(tuple(size), Image.LANCZOS)
            im.save(png, optimize=True)
    return png


# --------------------------------------------------------------------------------------------
# command line


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from exc
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="tmav replay",
        description="Play one episode per policy on the same wind and seed (same start, same wind) and "
        "write them side by side into one Rerun .rrd recording.",
    )
    ap.add_argument("--policy", action="append", metavar="SPEC", default=None,
                    help="paper, paper+I+FF or a saved PPO policy directory; repeat for several "
                         "(default: paper, plus agents/policies/residual_<config> when it exists)")
    ap.add_argument("--compare", action="append", metavar="SPEC", default=None,
                    help="more policies to play next to --policy (repeatable)")
    ap.add_argument("--config", choices=CONFIGS, default="tethered", help="tethered (default) or free flight")
    ap.add_argument("--wind", default=None,
                    help="paper-3/5/7/9 (X wind at 0.5 Hz), random, none or an amplitude in m/s (default paper-9, "
                         "or the task's)")
    ap.add_argument("--task", default=None, choices=REPLAY_TASKS,
                    help="a registered task's episode instead of the default one (tmav evaluate's task names)")
    ap.add_argument("--seed", type=int, default=0, help="episode seed: start offset (and random wind) (default 0)")
    ap.add_argument("--seconds", type=_positive_float, default=None, metavar="S",
                    help="episode length in s (default: the env's 10 s); a multiple of 0.02")
    ap.add_argument("--out", default=str(DEFAULT_OUT), metavar="DIR|FILE.rrd",
                    help="output directory (file <config>_<wind>_seed<seed>.rrd) or .rrd path (default out/replay)")
    ap.add_argument("--png", default=None, metavar="FILE", help="also draw the episodes with matplotlib into FILE")
    ap.add_argument("--screenshot", default=None, metavar="FILE",
                    help="also save a 1600x900 picture of the recording in the real viewer, rendered headless "
                         "(needs a GPU or Mesa lavapipe: apt-get install mesa-vulkan-drivers)")
    ap.add_argument("--spawn", action="store_true", help="open the Rerun viewer on the file (needs a display)")
    return ap


def cli(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.policy is None and args.compare is None:
        specs = default_policies(args.config)
    else:
        specs = list(args.policy or ["paper"]) + list(args.compare or [])
    from tmav_gym import replay as rp

    try:
        rp._import_rerun()
    except ImportError as exc:  # the message says what to install
        print(f"tmav replay: {exc}", file=sys.stderr)
        return 2
    try:
        path = record(specs, config=args.config, wind=args.wind, seed=args.seed, out=args.out, spawn=args.spawn,
                      seconds=args.seconds, png=args.png, screenshot_png=args.screenshot, verbose=True, task=args.task)
    except (*USER_ERRORS, ValueError) as exc:  # not a saved policy, bad wind, layout mismatch, missing extra, ...
        print(f"tmav replay: {exc}", file=sys.stderr)
        return 2
    except ScreenshotError as exc:  # the viewer could not render the screenshot; the .rrd is written
        out = output_path(args.out, args.config, episode_label(args.wind, args.task), args.seed)
        print(f"Wrote {out}; open it with: rerun {out}")
        print(f"tmav replay: no screenshot: {exc}", file=sys.stderr)
        return 2
    print(f"Wrote {path}; open it with: rerun {path}")
    if args.png:
        print(f"Wrote {args.png}")
    if args.screenshot:
        print(f"Wrote {args.screenshot} (Rerun viewer, headless)")
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
