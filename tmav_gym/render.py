"""The hover scene drawn for the envs' ``render_mode``: RGB frames (``"rgb_array"``) or a live
Rerun view (``"human"``).

    from tmav_gym.render import make_renderer
    r = make_renderer(mode, settings, width, height)
    frame = r(info)   # (height, width, 3) uint8 for "rgb_array", None for "human"
    r.close()

``info`` is one env's info dict (reset or step). The envs import this module only when they
make a renderer, so matplotlib and rerun cost nothing with ``render_mode=None``.

The scene: the ground, the anchor at the origin, the target ``r_d``, the tether through its
nodes with each element coloured by its axial force (``element_tension``; blue 0 N, grey, red at
the vehicle's weight ``m g``), the octocopter's 8 arms (arm 0 along X_B, red) and rotor discs
turned by the attitude quaternion, and the thrust vector (``THRUST_SCALE``) and the wind at the
vehicle (``WIND_SCALE``) as arrows from it. With a ground winch (an info with the winch keys,
``paid_out_length`` ...) also the drum at the anchor, coloured by its load cell (``drum_tension``)
on the tether's ramp; the tether's elements are then stretched against the paid-out length.

``"rgb_array"``: a fixed perspective camera frames the anchor and the target with room around
them; the octocopter is drawn ``VEHICLE_SCALE`` times its size (its 0.31 m arms would be 9 px
at 480 px); a text line gives the time, the RMS error (eq 26) and the tension at the vehicle,
and with a winch an inset bottom left the paid-out length, its rate and both load cells.
The few lines and polygons of the scene are projected in numpy onto a 2D matplotlib Axes (Agg
canvas, no pyplot) and drawn over a background rendered once: several times faster than
mplot3d, which also sorts whole collections by depth and drew the ground over the tether
(docs/rendering.md has the figures).

``"human"``: the scene streams to the Rerun viewer with the entity layout of
:mod:`tmav_gym.replay` (``/env/world/...``) on the timelines ``frame`` (one per call, so the view
follows the newest frame across episodes) and ``sim_time``. ``TMAV_RERUN_SAVE=<file.rrd>``
writes the stream to that file instead of spawning a viewer (headless machines, tests).
"""

from __future__ import annotations

import math
import os
import uuid
from typing import Any

import numpy as np

from . import replay
from .physics.params import P_ARM, P_GRAVITY, P_MASS, P_TETHER_LENGTH
from .physics.tether import element_geometry, tether_tension
from .physics.vehicle import rotation_matrix

__all__ = ["RERUN_SAVE", "Camera", "FrameRenderer", "LiveView", "element_tension", "has_winch", "make_renderer"]

RERUN_SAVE = "TMAV_RERUN_SAVE"  # environment variable: human mode writes to this .rrd instead of a viewer
THRUST_SCALE = 0.1  # m of arrow per N of thrust
WIND_SCALE = 0.4  # m of arrow per m/s of wind
VEHICLE_SCALE = 3.0  # the frames draw the octocopter this many times its size, so that its attitude reads
DRUM_SCALE = 1.6  # the frames draw the winch drum this many times the replay's symbol (replay.DRUM_DRAW_RADIUS)
AZIMUTH = math.radians(-60.0)  # camera direction from the scene centre, from +X toward +Y
ELEVATION = math.radians(25.0)  # camera height angle above the ground
DISTANCE = 3.0  # camera distance from the scene centre, in framed heights (mild perspective)
ROTOR_POINTS = 16  # vertices of a rotor disc outline


def element_tension(nodes: np.ndarray, p: np.ndarray, length: float | None = None) -> np.ndarray:
    """The axial force of every tether element (N, (n-1,)) from the node positions (n, 3) m: eqs
    8-10 of the simulator (``physics.tether``) with the elongation rate set to zero, since an info
    carries node positions only (the damper's share is left out). ``length`` (m) is the tether's
    unstretched length, a winch's paid-out length; None: the configured one in ``p``."""
    nodes = np.ascontiguousarray(nodes, dtype=np.float64)
    if length is not None:  # a winch: the elements' rest length follows the drum
        p = p.copy()
        p[P_TETHER_LENGTH] = float(length)
    _, length, _ = element_geometry(nodes, np.zeros_like(nodes))
    return tether_tension(length, np.zeros_like(length), p)


class _Scene:
    """What both modes draw the same way: sizes, scales and the per-step quantities of an info."""

    def __init__(self, settings: Any):
        p = settings.p
        self.p = p
        self.tethered = bool(settings.cfg.tethered)
        self.target = np.asarray(settings.target, dtype=float)
        self.arm_length = float(p[P_ARM])  # m
        self.tension_max = float(p[P_MASS] * p[P_GRAVITY])  # N, red end of the tether ramp: the vehicle's weight
        # the framed box: the anchor and every target an episode may have (``target_range`` draws one
        # per episode), with room for the tether's sway around them
        aside, top = float(np.abs(self.target[:2]).max()), float(self.target[2])
        if getattr(settings, "target_range", None) is not None:
            _, height_high, radius = settings.target_range
            aside, top = max(aside, radius), max(top, height_high)
        reach = max(math.hypot(aside, top), 1.0)
        self.half_width = aside + 0.25 * reach  # m
        self.height = max(top, 0.0) + 0.1 * reach  # m
        # the ground square: the tether's reach around the anchor, beyond the frame's edges
        length = settings.cfg.tether.length if self.tethered else 0.0
        self.ground_half_extent = float(math.ceil(max(length, reach, self.half_width)))

    def nodes_and_tension(self, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        nodes = np.asarray(info["tether_nodes"], dtype=float)
        if nodes.shape[0] < 2:
            return np.zeros((0, 3)), np.zeros(0)
        return nodes, element_tension(nodes, self.p, info.get("paid_out_length"))


def has_winch(info: dict[str, Any]) -> bool:
    """Whether an info comes from a winch env (it carries the winch's keys)."""
    return any(key in info for key in replay.WINCH_KEYS)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """The convex hull (k, 2) of 2D points (m, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def chain(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0.0:
                out.pop()
            out.append(q)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


# --------------------------------------------------------------------------------------------
# rgb_array


class Camera:
    """A fixed pinhole camera: world points (k, 3) m -> pixel coordinates (k, 2) (column, row).

    It looks at the centre of the box ``|x|, |y| <= half_width``, ``0 <= z <= height`` from
    ``AZIMUTH`` / ``ELEVATION``, scaled so that the box fills ``width`` x ``height_px`` less a margin
    (a larger one at the top, for the text line)."""

    def __init__(self, half_width: float, height: float, width_px: int, height_px: int):
        centre = np.array([0.0, 0.0, 0.5 * height])
        view = np.array([math.cos(ELEVATION) * math.cos(AZIMUTH), math.cos(ELEVATION) * math.sin(AZIMUTH),
                         math.sin(ELEVATION)])
        self.eye = centre + DISTANCE * max(height, 2.0 * half_width) * view
        forward = -view
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        self.rotation = np.stack([right, up, forward])  # world -> camera frame (rows: its axes)
        corners = np.array([[x, y, z] for x in (-half_width, half_width) for y in (-half_width, half_width)
                            for z in (0.0, height)])
        uv = self._image_plane(corners)
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        margin = 0.04 * min(width_px, height_px)
        top = 0.09 * height_px
        self.scale = min((width_px - 2 * margin) / (hi[0] - lo[0]), (height_px - margin - top) / (hi[1] - lo[1]))
        mid = 0.5 * (lo + hi)
        self.col0 = 0.5 * width_px - self.scale * mid[0]
        self.row0 = top + 0.5 * (height_px - margin - top) + self.scale * mid[1]

    def _image_plane(self, points: np.ndarray) -> np.ndarray:
        c = (np.asarray(points, dtype=float) - self.eye) @ self.rotation.T
        return c[:, :2] / c[:, 2:3]

    def __call__(self, points: np.ndarray) -> np.ndarray:
        uv = self._image_plane(np.reshape(points, (-1, 3)))
        return np.stack([self.col0 + self.scale * uv[:, 0], self.row0 - self.scale * uv[:, 1]], axis=1)


def _rgb(color: list[int]) -> tuple[float, float, float]:
    return tuple(c / 255.0 for c in color)


class _TextLine:
    """One line of labelled numbers in a monospaced font, at pixel (x, y) of the frame.

    The labels are drawn into the background; each frame pastes the numbers' characters from
    cells rendered once, over the figure's face colour (laying out and rendering text at every
    draw would cost matplotlib about as much as the whole rest of a frame)."""

    CHARACTERS = "0123456789.- nafi"  # what fixed-point numbers print, NaN and inf included

    def __init__(self, ax: Any, fields: list[tuple[str, str, str]], x: float, y: float, size: float, face: Any):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        style = {"fontsize": size, "family": "DejaVu Sans Mono", "va": "top", "ha": "left"}
        self.formats = [fmt for _, fmt, _ in fields]
        widths = [len(fmt.format(0.0)) for fmt in self.formats]
        ax.text(x, y, "".join(label + " " * w + unit for (label, _, unit), w in zip(fields, widths)), **style)
        probe = ax.text(0.0, 0.0, "0" * 40, **style)
        advance = probe.get_window_extent(ax.figure.canvas.get_renderer()).width / 40  # px per character
        probe.remove()
        self.cell = (math.ceil(1.5 * size), math.ceil(advance))  # (rows, columns) of one character
        self.columns = []  # per field, the left pixel column of each character of its number
        offset = 0  # characters
        for (label, _, unit), w in zip(fields, widths):
            offset += len(label)
            self.columns.append([int(x + round((offset + k) * advance)) for k in range(w)])
            offset += w + len(unit)
        self.row = int(y)
        # the cells: the characters side by side, one cell plus a gap apart, rendered like the labels
        rows, cols = self.cell
        pitch = cols + 2
        strip = Figure(figsize=(len(self.CHARACTERS) * pitch / 72.0, rows / 72.0), dpi=72, facecolor=face)
        canvas = FigureCanvasAgg(strip)
        for k, ch in enumerate(self.CHARACTERS):
            strip.text(k * pitch / strip.bbox.width, 1.0, ch, **style)
        canvas.draw()
        image = np.asarray(canvas.buffer_rgba())[:, :, :3]
        self.cells = {ch: image[:, k * pitch:k * pitch + cols].copy() for k, ch in enumerate(self.CHARACTERS)}

    def paste(self, frame: np.ndarray, values: tuple[float, ...]) -> None:
        rows, cols = self.cell
        blank = self.cells[" "]
        for fmt, columns, value in zip(self.formats, self.columns, values):
            for col, ch in zip(columns, fmt.format(float(value))):  # a wider number loses its last characters
                frame[self.row:self.row + rows, col:col + cols] = self.cells.get(ch, blank)


class FrameRenderer:
    """``render_mode="rgb_array"``: ``renderer(info)`` -> a new (height, width, 3) uint8 frame.

    The figure is built once: the static scene (sky, ground, grid, axes, anchor, tension ramp,
    labels) is drawn into a background, and each frame restores it, draws only the moving artists
    and pastes the text line's numbers."""

    def __init__(self, settings: Any, width: int, height: int):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import FancyArrowPatch, Polygon

        self.width, self.height = int(width), int(height)
        scene = _Scene(settings)
        self.scene = scene
        self.camera = Camera(scene.half_width, scene.height, self.width, self.height)
        px = min(self.width, self.height) / 480.0  # sizes below are pixels of a 480 px frame
        self.fig = Figure(figsize=(self.width / 72.0, self.height / 72.0), dpi=72)  # 1 pt = 1 px
        self.canvas = FigureCanvasAgg(self.fig)
        self.fig.patch.set_facecolor((0.93, 0.95, 0.98))
        ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_xlim(0.0, self.width)
        ax.set_ylim(self.height, 0.0)  # data coordinates are pixels, row 0 at the top
        ax.set_axis_off()
        self.ax = ax
        cam = self.camera

        # ---- static scene
        g = scene.ground_half_extent
        ground = cam([[-g, -g, 0.0], [g, -g, 0.0], [g, g, 0.0], [-g, g, 0.0]])
        ax.add_patch(Polygon(ground, closed=True, facecolor=_rgb(replay.GROUND_COLOR), edgecolor="none", zorder=0))
        spacing = replay.grid_spacing(g)
        ticks = np.arange(-g, g + 0.5 * spacing, spacing)
        grid = [cam([[x, -g, 0.0], [x, g, 0.0]]) for x in ticks] + [cam([[-g, y, 0.0], [g, y, 0.0]]) for y in ticks]
        ax.add_collection(LineCollection(grid, colors=[_rgb(replay.GRID_COLOR)], linewidths=0.8 * px, zorder=1))
        for axis, label, color in ((0, "x", (0.85, 0.2, 0.2)), (1, "y", (0.2, 0.7, 0.3))):
            tip = np.zeros(3)
            tip[axis] = 2.0 * spacing
            a, b = cam([np.zeros(3), tip])
            ax.annotate("", xy=b, xytext=a, arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.5 * px}, zorder=2)
            ax.text(*(b + 6 * px * (b - a) / max(np.linalg.norm(b - a), 1e-9)), label, color=color,
                    fontsize=10 * px, ha="center", va="center", zorder=2)
        if scene.tethered:
            (c, r), = cam(np.zeros(3))
            ax.plot([c], [r], marker="s", ms=8 * px, color=_rgb(replay.ANCHOR_COLOR), zorder=3)
            self._tension_ramp(ax, px)

        # ---- moving artists, drawn in this order over the background
        self.shadow = Line2D([], [], marker="o", ms=7 * px, ls="none", color=(0.0, 0.0, 0.0, 0.25))
        self.tether = LineCollection([], linewidths=3.0 * px, capstyle="round")
        self.nodes = Line2D([], [], marker="o", ms=3.5 * px, ls="none", color=_rgb(replay.NODE_COLOR))
        self.rotors = PolyCollection([], facecolors=[(*_rgb(c), 0.55) for c in replay.ROTOR_COLORS],
                                     edgecolors=[_rgb(c) for c in replay.ROTOR_COLORS], linewidths=0.8 * px)
        self.arms = LineCollection([], colors=[_rgb(c) for c in replay.ARM_COLORS], linewidths=2.0 * px,
                                   capstyle="round")
        # the episode's target (a task may draw one per episode), drawn over the vehicle that hides it otherwise
        self.target = Line2D([], [], marker="o", ms=10 * px, mfc="none", mec=_rgb(replay.TARGET_COLOR), mew=2 * px)
        arrow = {"arrowstyle": "-|>", "mutation_scale": 12 * px, "lw": 2.0 * px, "shrinkA": 0, "shrinkB": 0}
        self.thrust = FancyArrowPatch((0, 0), (1, 1), color=_rgb(replay.THRUST_COLOR), **arrow)
        self.wind = FancyArrowPatch((0, 0), (1, 1), color=_rgb(replay.WIND_COLOR), **arrow)
        self.moving = [self.shadow, self.tether, self.nodes, self.rotors, self.arms, self.target, self.thrust, self.wind]
        self.winch: _WinchOverlay | None = None  # built at the first info with the winch's keys
        for artist in self.moving:
            ax.add_artist(artist)
            artist.set_animated(True)  # left out of the background
        fields = [("t ", "{:7.2f}", " s"), ("  RMS error ", "{:6.3f}", " m")]
        if scene.tethered:
            fields.append(("  tension ", "{:6.1f}", " N"))
        self.text = _TextLine(ax, fields, 8 * px, 8 * px, 12 * px, self.fig.get_facecolor())
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        arm = VEHICLE_SCALE * scene.arm_length  # m, as drawn
        self.tips = replay.arm_tips(arm)  # body frame, m
        angle = np.linspace(0.0, 2.0 * math.pi, ROTOR_POINTS, endpoint=False)
        disc = replay.ROTOR_RADIUS * arm * np.stack([np.cos(angle), np.sin(angle), 0.0 * angle], axis=1)
        self.rotor_outlines = self.tips[:, None, :] + disc[None, :, :]  # (8, ROTOR_POINTS, 3) body frame, m

    def _tension_ramp(self, ax: Any, px: float) -> None:
        """A small colour bar of the tether ramp, bottom right."""
        ramp = replay.tension_colors(np.linspace(0.0, self.scene.tension_max, 64), self.scene.tension_max)
        w, h = 110 * px, 8 * px
        x0, y1 = self.width - w - 10 * px, self.height - 22 * px
        ax.imshow(ramp[None, :, :], extent=(x0, x0 + w, y1, y1 - h), aspect="auto", interpolation="bilinear",
                  zorder=4)
        ax.set_xlim(0.0, self.width)  # imshow resets the limits
        ax.set_ylim(self.height, 0.0)
        style = {"fontsize": 9 * px, "va": "top", "zorder": 4}
        ax.text(x0, y1 + 2 * px, "0 N", ha="left", **style)
        ax.text(x0 + w, y1 + 2 * px, f"{self.scene.tension_max:.0f} N", ha="right", **style)
        ax.text(x0 + 0.5 * w, y1 - h - 2 * px, "tether tension", ha="center", fontsize=9 * px, va="bottom", zorder=4)

    def __call__(self, info: dict[str, Any]) -> np.ndarray:
        cam = self.camera
        scene = self.scene
        winch = None
        if has_winch(info):
            if self.winch is None:
                self.winch = _WinchOverlay(self)
            winch = self.winch
        pos = np.asarray(info["position"], dtype=float)
        R = rotation_matrix(np.ascontiguousarray(info["quaternion"], dtype=np.float64))

        (c, r), = cam([pos[0], pos[1], 0.0])
        self.shadow.set_data([c], [r])
        (c, r), = cam(np.asarray(info["target"], dtype=float))
        self.target.set_data([c], [r])
        nodes, tension = scene.nodes_and_tension(info)
        if nodes.shape[0]:
            xy = cam(nodes)
            self.tether.set_segments(np.stack([xy[:-1], xy[1:]], axis=1))
            self.tether.set_colors(replay.tension_colors(tension, scene.tension_max) / 255.0)
            self.nodes.set_data(xy[1:-1, 0], xy[1:-1, 1])
        tips = cam(pos + self.tips @ R.T)
        (c, r), = cam(pos)
        self.arms.set_segments([[(c, r), tip] for tip in tips])
        rotors = cam(pos + self.rotor_outlines.reshape(-1, 3) @ R.T).reshape(self.rotor_outlines.shape[0], -1, 2)
        self.rotors.set_verts(rotors)
        self._arrow(self.thrust, pos, np.asarray(info["thrust_vector"], dtype=float) * THRUST_SCALE)
        self._arrow(self.wind, pos, np.asarray(info["wind"], dtype=float) * WIND_SCALE)

        if winch is None:
            self.canvas.restore_region(self.background)
            moving = self.moving
        else:
            winch.update(info)
            self.canvas.restore_region(winch.background)
            moving = [self.shadow, winch.drum, *self.moving[1:]]  # the tether leaves the drum: drawn over it
        for artist in moving:
            self.ax.draw_artist(artist)
        frame = np.array(self.canvas.buffer_rgba())[:, :, :3]
        self.text.paste(frame, (info["time"], info["rms_error"], info["tether_tension"]))
        if winch is not None:
            winch.paste(frame, info)
        return frame

    def _arrow(self, arrow: Any, origin: np.ndarray, vector: np.ndarray) -> None:
        a, b = self.camera([origin, origin + vector])
        arrow.set_positions(a, b)
        arrow.set_visible(bool(np.hypot(*(b - a)) > 1.0))  # a zero vector (the reset's thrust) has no arrow

    def close(self) -> None:
        self.fig.clear()


class _WinchOverlay:
    """What a frame of a winch env adds: the drum at the anchor (its silhouette and near end face,
    coloured by the drum's load cell) and an inset with the paid-out length, its rate and both load
    cells. Built lazily, so that the frames of an info without the winch's keys stay as they were:
    its labels go into a second background, copied from the renderer's figure."""

    FIELDS = (
        ("paid out ", "{:6.2f}", " m"),
        ("rate     ", "{:6.2f}", " m/s"),
        ("T vehicle", "{:6.1f}", " N"),
        ("T drum   ", "{:6.1f}", " N"),
    )
    KEYS = ("paid_out_length", "paid_out_rate", "tether_tension", "drum_tension")

    def __init__(self, r: FrameRenderer):
        from matplotlib.collections import PolyCollection
        from matplotlib.patches import FancyBboxPatch

        self.scene = r.scene
        ax = r.ax
        px = min(r.width, r.height) / 480.0
        # the drum as drawn: the 3D replay's symbol, enlarged, centred at the anchor
        radius, width = DRUM_SCALE * replay.DRUM_DRAW_RADIUS, DRUM_SCALE * replay.DRUM_DRAW_WIDTH
        axis = np.asarray(replay.DRUM_AXIS, dtype=float)
        u = np.cross(axis, [0.0, 0.0, 1.0])
        u = u / np.linalg.norm(u) if np.linalg.norm(u) > 0 else np.array([1.0, 0.0, 0.0])
        v = np.cross(axis, u)
        angle = np.linspace(0.0, 2.0 * math.pi, 2 * ROTOR_POINTS, endpoint=False)
        ring = radius * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v)
        ends = [ring + 0.5 * width * axis, ring - 0.5 * width * axis]
        # the end face that turns toward the camera (the camera is fixed: once)
        near = ends[0] if float(np.dot(axis, r.camera.eye)) > 0.0 else ends[1]
        cam = r.camera
        self.drum = PolyCollection([_convex_hull(cam(np.concatenate(ends))), cam(near)],
                                   edgecolors=[(0.15, 0.15, 0.15)], linewidths=1.0 * px)
        self.drum.set_animated(True)
        ax.add_artist(self.drum)

        # the inset: a box of the figure's colour (the pasted digits carry it) with one line per field
        size = 11 * px
        pitch = math.ceil(1.5 * size) + 2 * px
        x0, y0 = 8 * px, r.height - 10 * px - len(self.FIELDS) * pitch - 14 * px
        face = r.fig.get_facecolor()
        box = FancyBboxPatch((x0, y0), 150 * px, len(self.FIELDS) * pitch + 16 * px, boxstyle=f"round,pad={2 * px}",
                             facecolor=face, edgecolor=(0.5, 0.5, 0.5), linewidth=0.8 * px, zorder=2.5)
        ax.add_patch(box)  # over the ground and the grid, under the texts (zorder 3)
        ax.text(x0 + 6 * px, y0 + 2 * px, "winch", fontsize=9 * px, fontweight="bold", va="top", ha="left")
        self.lines = [_TextLine(ax, [field], x0 + 6 * px, y0 + 14 * px + k * pitch, size, face)
                      for k, field in enumerate(self.FIELDS)]
        r.canvas.draw()
        self.background = r.canvas.copy_from_bbox(r.fig.bbox)

    def update(self, info: dict[str, Any]) -> None:
        color = replay.tension_colors(np.array([info.get("drum_tension", np.nan)], dtype=float),
                                      self.scene.tension_max)[0] / 255.0
        self.drum.set_facecolors([color, 0.8 * color])  # the end face a little darker: it reads as a cylinder

    def paste(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        for line, key in zip(self.lines, self.KEYS):
            line.paste(frame, (info.get(key, math.nan),))


# --------------------------------------------------------------------------------------------
# human


class LiveView:
    """``render_mode="human"``: every call streams the scene of ``info`` to the Rerun viewer
    (spawned, or reused when one listens already) or, with ``TMAV_RERUN_SAVE`` set, to that file.
    Returns None."""

    WORLD = "/env/world"
    FRAME_TIMELINE = "frame"

    def __init__(self, settings: Any):
        rr = replay._import_rerun()
        import rerun.blueprint as rrb

        self.rr = rr
        self.scene = _Scene(settings)
        blueprint = rrb.Blueprint(rrb.Spatial3DView(origin=self.WORLD, name="TetheredHover"),
                                  rrb.TimePanel(timeline=self.FRAME_TIMELINE), collapse_panels=True)
        path = os.environ.get(RERUN_SAVE)
        if not path:
            exe = replay.viewer_executable()
            if exe is None:
                raise RuntimeError("render_mode='human' shows the scene in the Rerun viewer, but no 'rerun' executable "
                                   f"was found: pip install rerun-sdk, or set {RERUN_SAVE}=scene.rrd to write a file")
            if not replay.has_display():
                raise RuntimeError("render_mode='human' shows the scene in the Rerun viewer, which needs a display "
                                   f"(DISPLAY/WAYLAND_DISPLAY unset): set {RERUN_SAVE}=scene.rrd to write the "
                                   "scene to a file instead, or use render_mode='rgb_array'")
        self.rec = rr.RecordingStream("tmav_gym", recording_id=uuid.uuid4())
        if path:
            self.rec.save(path, default_blueprint=blueprint)
        else:
            rr.spawn(executable_path=exe, recording=self.rec, default_blueprint=blueprint)
        self.rec.send_recording_name("TetheredHover (live)")
        self.frame = 0

    def __call__(self, info: dict[str, Any]) -> None:
        rr, scene = self.rr, self.scene
        t = float(info["time"])
        step = {
            "time": [t],
            "position": [info["position"]],
            "quaternion": [info["quaternion"]],
            "target": info["target"],
            "thrust_vector": [info["thrust_vector"]],
            "wind": [info["wind"]],
            "arm_length": scene.arm_length,
        }
        nodes, tension = scene.nodes_and_tension(info)
        if nodes.shape[0]:
            step["tether_nodes"] = [nodes]
            step["element_tension"] = [tension]
        for key in replay.WINCH_KEYS:  # the drum at the anchor (replay.log_scene_static / send_scene)
            if key in info:
                step[key] = [info[key]]
        ep = replay._normalize_episode("env", step)
        if self.frame == 0:
            replay.log_scene_static(rr, self.rec, self.WORLD, ep, color=replay._episode_color(0),
                                    half_extent=scene.ground_half_extent)
        indexes = [rr.TimeColumn(self.FRAME_TIMELINE, sequence=[self.frame]), replay._time_column(rr, ep["time"])]
        replay.send_scene(rr, self.rec, self.WORLD, ep, indexes, thrust_scale=THRUST_SCALE,
                          wind_scale=WIND_SCALE, tension_max=scene.tension_max)
        self.frame += 1

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()  # finishes a file sink (its footer written)


def make_renderer(mode: str, settings: Any, width: int = 480, height: int = 480) -> FrameRenderer | LiveView:
    """The renderer of ``render_mode`` ``mode`` for envs of ``settings`` (``tmav_gym.envs._settings.Settings``)."""
    if mode == "rgb_array":
        return FrameRenderer(settings, width, height)
    if mode == "human":
        return LiveView(settings)
    raise ValueError(f"make_renderer: mode must be 'rgb_array' or 'human', got {mode!r}")
