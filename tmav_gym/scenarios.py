"""The paper's Section 4 runs: hover at [0, 0, 10] m in a sinusoidal X wind, free versus tethered
(Fig. 4), and the tether's shape under constant winds (Fig. 5).

Set-up (Section 4): the vehicle starts at r = [0, 0, 0] (on the ground at the anchor, the tether
coiled on the ground), is commanded to r_d = [0, 0, 10] m and flies for 10 s at T = 2 ms, the
paper's controller (eqs 18-25) updated every physics step. The wind blows along X_R,
u(t) = A sin(2 pi 0.5 t) with A = 3, 5, 7, 9 m/s.

Error measure: eq 26 per sample, E(t) = sqrt((e_x^2 + e_y^2 + e_z^2) / 3), e = r - r_d, and its RMS
over samples:

* ``rms_total``: over every sample of the run (t = 0 .. 10 s, the 10 m climb included; this is
  dominated by the climb and barely tells free from tethered flight);
* ``rms_hover``: over the hover window ``HOVER_WINDOW`` = t in [6, 10] s, exactly two periods of
  the 0.5 Hz wind (an RMS over a whole number of periods does not depend on where the window
  falls in the cycle). Why 6 s: the climb is a 10 m step taken at the thrust limit (f_max); every
  case reaches the target height at about 2 s, free flight then overshoots by up to 1.2 m (9 m/s)
  near 2.5-3 s, and every free case stays within 2 % of the step (0.2 m) of its final height
  from 3.8 s on (``climb_settling_time``, reported per case). The free runs' error becomes
  periodic: comparing one wind period with the next, it still differs by up to 2.2 cm from
  t = 5 s (as large as the hover error itself; starting the window at 5 s changes the free 5 m/s
  RMS by 16 %), but by at most 2.3 mm from t = 6 s. The tethered vehicle is done climbing by then
  too, but not with its tether: lifting the coiled tether off the ground sets it whipping, and
  that motion pulls the vehicle down for tens of seconds (at 3 m/s the mean F_t,z over 6-10 s is
  -5.75 N; at rest, and at 3 m/s once settled, -2.57 N). ``rms_hover_about_mean`` gives the RMS
  of the oscillation alone (the error minus its mean over the window). The same window is used
  for every case: it is the paper's.
* ``rms_settled``: over ``SETTLED_WINDOW`` = t in [30, 40] s of the same runs continued to 40 s,
  the hover once the take-off transient has gone. Mean e_z of the tethered runs per wind period
  (accurate integrator, m):

      A [m/s]   6-8 s    10-12 s  20-22 s  28-30 s  30-32 s  38-40 s | [30, 40] s  [40, 60] s
      3        -0.465   -0.355   -0.246   -0.191   -0.191   -0.191  |  -0.1915    -0.1915
      5        -0.437   -0.324   -0.263   -0.265   -0.258   -0.266  |  -0.2632    -0.2636
      7        -0.441   -0.352   -0.354   -0.350   -0.349   -0.347  |  -0.3481    -0.3471
      9        -0.394   -0.372   -0.390   -0.389   -0.389   -0.389  |  -0.3893    -0.3892

  [30, 40] s is the first 10 s block whose mean e_z is within 1.0 mm of the 40-60 s mean at every
  amplitude (within 1.4 mm of the 60-200 s mean; the sag is 190-390 mm); [20, 30] s is still
  22 mm off at 3 m/s. At 5 m/s the hover never becomes periodic: its period means wander between
  -0.245 and -0.285 m with a ~10 s beat, which a 10 s window spans (60-200 s mean: -0.2646 m).
  Still air, not one of the paper's cases, settles last: -0.204 m over [30, 40] s against
  -0.1917 m over [40, 60] s.

Why the tethered vehicle hangs low: the height loop (eqs 21-22) is PD with the exact feed-forward
m g / v_3 and no integral action, so in a steady hover m k1 mean(e_z) = mean(F_t,z) (eq 6; the
frame drag of eq 7 is horizontal). ``static_hover`` predicts it from the tether at rest in still air
(``physics.statics.static_tether``, the pull of eq 17); ``sag_budget`` sets that beside the settled
mean pull and e_z of each run: the rest is the pull of the wind's drag on the swinging cable.

``reproduce`` runs the 8 cases, the Fig. 5 runs, checks the paper's three claims, computes the sag
budget and writes the figures (PNG, matplotlib Agg).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import sim
from .config import SimConfig, load_config
from .physics.params import C_K1, C_MASS
from .physics import params as P

TARGET = (0.0, 0.0, 10.0)  # m, r_d (Section 4)
START = (0.0, 0.0, 0.0)  # m, r(0) (Section 4)
DURATION = 10.0  # s (Section 4)
WIND_FREQUENCY = 0.5  # Hz (Section 4)
AMPLITUDES = (3.0, 5.0, 7.0, 9.0)  # m/s (Section 4)
CONFIGS = ("free", "tethered")
HOVER_WINDOW = (6.0, 10.0)  # s, see the module docstring
SETTLED_WINDOW = (30.0, 40.0)  # s, the runs continued past DURATION; see the module docstring
FIG5_WIND_SPEEDS = (0.0, 3.0, 5.0, 7.0, 9.0)  # m/s, constant X wind (Fig. 5)
FIG5_NODES = 9  # Fig. 5: "geometry of the tether for 9 nodes"
FIG5_SETTLE = 30.0  # s of flight in the constant wind before the tether shape is taken
SETTLE_BAND = 0.02  # fraction of the 10 m climb used for ``climb_settling_time``


def error_rms(error: np.ndarray) -> np.ndarray:
    """Eq 26 per sample: sqrt((e_x^2 + e_y^2 + e_z^2) / 3) for errors (..., 3) in m."""
    error = np.asarray(error, dtype=float)
    return np.sqrt(np.sum(error**2, axis=-1) / 3.0)


def rms_over(error: np.ndarray, t: np.ndarray, window: tuple[float, float] | None = None) -> float:
    """sqrt(mean over samples in ``window`` (inclusive, s) of (e_x^2 + e_y^2 + e_z^2)/3); nan if empty."""
    error = np.asarray(error, dtype=float)
    if window is None:
        mask = np.ones(len(t), dtype=bool)
    else:
        mask = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if not mask.any():
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(error[mask] ** 2, axis=-1) / 3.0)))


def sinusoidal_wind(amplitude: float, frequency: float = WIND_FREQUENCY, phase: float = 0.0,
                    direction: tuple[float, float] = (1.0, 0.0), mean=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The wind vector (``physics.params`` W_* layout): mean + amplitude sin(2 pi f t + phase) along direction."""
    w = np.zeros(P.N_WIND)
    w[P.W_MEAN_X], w[P.W_MEAN_Y], w[P.W_MEAN_Z] = mean
    w[P.W_AMPLITUDE] = amplitude
    w[P.W_FREQUENCY] = frequency
    w[P.W_PHASE] = phase
    norm = math.hypot(*direction)
    w[P.W_DIR_X], w[P.W_DIR_Y] = (direction[0] / norm, direction[1] / norm) if norm > 0 else (1.0, 0.0)
    return w


NO_GUSTS = np.zeros((0, 3))


def kernel_settings(cfg: SimConfig) -> tuple[float, int, int]:
    """(physics step h in s, integrator code, accurate sub-steps) for the ``sim`` kernels."""
    code = sim.INTEGRATOR_ACCURATE if cfg.sim.integrator == "accurate" else sim.INTEGRATOR_FIXED
    return cfg.sim.sim_dt, code, cfg.sim.substeps


def paper_config() -> SimConfig:
    """The paper's parameters with the accurate integrator: the 2 ms step alone is not converged in
    the slack-and-snap hover (``benchmarks/accuracy.py``), and these are the numbers people compare."""
    return SimConfig().replace(sim={"integrator": "accurate"})


def case_config(config: str, attitude: str | None = "geometric", base: SimConfig | None = None) -> SimConfig:
    """The simulator configuration of a case: ``base`` (default: ``paper_config()``) in free or tethered flight."""
    if config not in CONFIGS:
        raise ValueError(f"config must be 'free' or 'tethered', got {config!r}")
    cfg = base if base is not None else paper_config()
    over: dict[str, Any] = {"tethered": config == "tethered"}
    if attitude is not None:
        over["attitude"] = {"mode": attitude}
    return cfg.replace(**over)


@dataclass
class CaseResult:
    """One Section 4 run. Arrays per sample k = 0..n_steps at t = k T, over the paper's ``duration``
    and, when there is a ``settled_window``, on to its end."""

    config: str
    wind_amplitude: float  # m/s
    t: np.ndarray  # (N,) s
    position: np.ndarray  # (N, 3) m
    error: np.ndarray  # (N, 3) m, r - r_d
    tether_force: np.ndarray  # (N, 3) N, on the vehicle
    rms_total: float  # m, over t in [0, duration]
    rms_hover: float  # m
    hover_window: tuple[float, float]  # s
    climb_settling_time: float  # s: after it, |e_z - e_z(duration)| stays below SETTLE_BAND x the climb
    attitude: str
    integrator: str
    duration: float = DURATION  # s, the paper's run; the columns of the paper are over t <= duration
    settled_window: tuple[float, float] | None = None  # s
    rms_settled: float = math.nan  # m
    wind_frequency: float = WIND_FREQUENCY  # Hz

    def window_mask(self, window: tuple[float, float] | None) -> np.ndarray:
        """Samples with t in ``window`` (inclusive, s); none for None."""
        if window is None:
            return np.zeros(len(self.t), dtype=bool)
        return (self.t >= window[0] - 1e-9) & (self.t <= window[1] + 1e-9)

    def mean_error(self, window: tuple[float, float] | None) -> np.ndarray:
        """Mean of e = r - r_d over ``window`` (m): the steady offset (nan if the window is empty)."""
        m = self.window_mask(window)
        return self.error[m].mean(axis=0) if m.any() else np.full(3, np.nan)

    def mean_tether_force(self, window: tuple[float, float] | None) -> np.ndarray:
        """Mean of F_t (eq 17) over ``window`` (N; nan if the window is empty)."""
        m = self.window_mask(window)
        return self.tether_force[m].mean(axis=0) if m.any() else np.full(3, np.nan)

    def rms_about_mean(self, window: tuple[float, float] | None) -> float:
        """Eq 26 RMS over ``window`` of e minus its mean there: the oscillation alone (m)."""
        m = self.window_mask(window)
        if not m.any():
            return float("nan")
        e = self.error[m] - self.error[m].mean(axis=0)
        return float(np.sqrt(np.mean(np.sum(e**2, axis=1) / 3.0)))

    @property
    def hover_mean_error(self) -> np.ndarray:
        return self.mean_error(self.hover_window)

    @property
    def rms_hover_about_mean(self) -> float:
        return self.rms_about_mean(self.hover_window)

    @property
    def settled_mean_error(self) -> np.ndarray:
        return self.mean_error(self.settled_window)

    @property
    def rms_settled_about_mean(self) -> float:
        return self.rms_about_mean(self.settled_window)

    @property
    def period_mean_e_z(self) -> np.ndarray:
        """Mean e_z (m) over each whole wind period [k P, (k + 1) P) of the run: how it settles."""
        period = 1.0 / self.wind_frequency
        k = np.floor(self.t / period + 1e-9).astype(int)
        whole = k < int(math.floor(self.t[-1] / period + 1e-9))
        return np.bincount(k[whole], weights=self.error[whole, 2]) / np.bincount(k[whole])

    @property
    def error_eq26(self) -> np.ndarray:
        """E(t) of eq 26 per sample, m."""
        return error_rms(self.error)

    def summary(self) -> dict[str, Any]:
        paper_end = int(np.searchsorted(self.t, self.duration + 1e-9)) - 1
        return {
            "config": self.config,
            "wind_amplitude": float(self.wind_amplitude),
            "duration": float(self.duration),
            "rms_total": _num(self.rms_total),
            "rms_hover": _num(self.rms_hover),
            "hover_window": [float(self.hover_window[0]), float(self.hover_window[1])],
            "rms_hover_about_mean": _num(self.rms_hover_about_mean),
            "hover_mean_error": [_num(float(x)) for x in self.hover_mean_error],
            "climb_settling_time": _num(self.climb_settling_time),
            "final_position": [float(x) for x in self.position[paper_end]],
            "settled_window": None if self.settled_window is None else [float(x) for x in self.settled_window],
            "rms_settled": _num(self.rms_settled),
            "rms_settled_about_mean": _num(self.rms_settled_about_mean),
            "settled_mean_error": [_num(float(x)) for x in self.settled_mean_error],
            "settled_mean_tether_force": [_num(float(x)) for x in self.mean_tether_force(self.settled_window)],
            "wind_period_mean_e_z": {"period": 1.0 / self.wind_frequency,
                                     "values": [_num(float(x)) for x in self.period_mean_e_z]},
            "attitude": self.attitude,
            "integrator": self.integrator,
        }


def _num(x: float) -> float | None:
    """JSON-safe float (None for nan/inf)."""
    return float(x) if math.isfinite(x) else None


def _settling_time(t: np.ndarray, ez: np.ndarray, band: float) -> float:
    outside = np.nonzero(np.abs(ez - ez[-1]) > band)[0]
    if len(outside) == 0:
        return float(t[0])
    k = outside[-1] + 1
    return float(t[k]) if k < len(t) else float("nan")


def run_case(
    config: str,
    wind_amplitude: float,
    *,
    attitude: str | None = "geometric",
    base_config: SimConfig | None = None,
    duration: float = DURATION,
    hover_window: tuple[float, float] | None = HOVER_WINDOW,
    settled_window: tuple[float, float] | None = None,
    wind_frequency: float = WIND_FREQUENCY,
    wind_phase: float = 0.0,
    target: Sequence[float] = TARGET,
    start: Sequence[float] = START,
    ctrl_every: int = 1,
) -> CaseResult:
    """One run of Section 4: from ``start`` (on the ground, tether coiled) to hover at ``target``.

    ``config``: "free" or "tethered"; ``wind_amplitude`` m/s of the X sinusoid at ``wind_frequency``
    Hz; the physics step and the integrator come from ``base_config`` (default: the paper's
    T = 2 ms, fixed ROS2 step); ``attitude`` "geometric", "ideal" or None (keep the config's).
    ``hover_window`` (s) is clipped to ``duration``; None = its second half. A ``settled_window``
    (s) continues the run to its end: the first ``duration`` s, and every number of the paper
    (``rms_total``, ``rms_hover``, ``climb_settling_time``), are the same as without it.
    """
    cfg = case_config(config, attitude, base_config)
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    h, integrator, substeps = kernel_settings(cfg)
    n_paper = int(round(duration / h))
    if n_paper < 1:
        raise ValueError(f"duration {duration} s is shorter than one step of {h} s")
    n_steps = n_paper
    if settled_window is not None:
        if not 0.0 <= settled_window[0] < settled_window[1]:
            raise ValueError(f"settled_window must be (start, end) with 0 <= start < end, got {settled_window}")
        n_steps = max(n_paper, int(round(settled_window[1] / h)))
    wind = sinusoidal_wind(wind_amplitude, wind_frequency, wind_phase)
    target_arr = np.asarray(target, dtype=float)
    state0 = sim.initial_state(np.asarray(start, dtype=float), params=p, n_nodes=n)
    states, forces = sim.run_baseline(state0, target_arr, 0.0, h, n_steps, ctrl_every, p, c, wind, NO_GUSTS, n,
                                      integrator, substeps)
    t = np.arange(n_steps + 1) * h
    pos = states[:, P.S_POS:P.S_POS + 3].copy()
    err = pos - target_arr
    paper = slice(0, n_paper + 1)
    t_end = float(t[n_paper])
    if hover_window is None:
        window = (0.5 * t_end, t_end)
    else:
        window = (float(hover_window[0]), min(float(hover_window[1]), t_end))
    settled = None if settled_window is None else (float(settled_window[0]), float(settled_window[1]))
    climb = max(abs(target_arr[2] - float(start[2])), 1e-9)
    return CaseResult(
        config=config,
        wind_amplitude=float(wind_amplitude),
        t=t,
        position=pos,
        error=err,
        tether_force=np.asarray(forces).copy(),
        rms_total=rms_over(err[paper], t[paper]),
        rms_hover=rms_over(err[paper], t[paper], window),
        hover_window=window,
        climb_settling_time=_settling_time(t[paper], err[paper, 2], SETTLE_BAND * climb),
        attitude=cfg.attitude.mode,
        integrator=cfg.sim.integrator,
        duration=t_end,
        settled_window=settled,
        rms_settled=rms_over(err, t, settled) if settled is not None else math.nan,
        wind_frequency=float(wind_frequency),
    )


# ---- why the tethered vehicle hangs low ---------------------------------------------------------


@dataclass
class StaticHover:
    """The tethered vehicle hovering in still air with its tether at rest: the steady height error
    of the PD height loop (eqs 21-22), e_z = F_t,z / (m k1), with F_t (eq 17) from the static tether
    (``physics.statics.static_tether``) hanging from the vehicle at that height."""

    height_error: float  # m, e_z at the static hover
    pull: float  # N, downward pull of the tether on the vehicle, -F_t,z
    tension: float  # N, of the vehicle's element (eq 8)
    half_element_weight: float  # N, the vehicle's share of its element's weight (eq 17)
    m_k1: float  # N/m, the height loop's stiffness: the controller's m times k1
    nodes: np.ndarray  # (n, 3) m, anchor first, vehicle last

    def to_dict(self) -> dict[str, Any]:
        return {"height_error": self.height_error, "pull": self.pull, "tension": self.tension,
                "half_element_weight": self.half_element_weight, "m_k1": self.m_k1,
                "nodes": self.nodes.tolist()}


def static_hover(base_config: SimConfig | None = None, target: Sequence[float] = TARGET) -> StaticHover:
    """Solve z = z_d + F_t,z(z) / (m k1) for the vehicle at rest right above the anchor's target
    column, the tether in its still-air static shape (``sim.initial_state`` builds it with
    ``static_tether``; ``sim.tether_readout`` gives eq 17's force on the vehicle). The left side
    minus the right grows with z (a higher vehicle stretches the tether more), so one root."""
    from scipy.optimize import brentq

    cfg = case_config("tethered", None, base_config)
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    m_k1 = float(c[C_MASS] * c[C_K1])
    still = sinusoidal_wind(0.0)
    x, y, z_d = (float(v) for v in target)

    def readout(z: float):
        state = sim.initial_state(np.array([x, y, z]), params=p, n_nodes=n)
        return sim.tether_readout(state, 0.0, p, still, NO_GUSTS, n)

    def residual(z: float) -> float:
        return z - z_d - float(readout(z)[0][2]) / m_k1

    # bracket: the tether pulls down, so the root is below z_d; step down until the residual turns
    step = max(p[P.P_LINEAR_DENSITY] * p[P.P_TETHER_LENGTH] * p[P.P_GRAVITY] / m_k1, 1e-3)
    hi = z_d
    while residual(hi) < 0.0:
        hi += step
    lo = hi - step
    while residual(lo) > 0.0:
        lo -= step
    z = brentq(residual, lo, hi, xtol=1e-12)
    force, tension, _, nodes = readout(z)
    half_weight = 0.5 * p[P.P_LINEAR_DENSITY] * p[P.P_TETHER_LENGTH] / (n - 1) * p[P.P_GRAVITY]
    return StaticHover(float(z - z_d), float(-force[2]), float(tension), float(half_weight), m_k1,
                       np.asarray(nodes).copy())


def sag_budget(cases: Sequence[CaseResult], static: StaticHover) -> list[dict[str, Any]]:
    """Per tethered case with a settled window: the static prediction of the settled mean e_z beside
    the measured one. ``cable_drag_pull`` (N) is the settled mean downward pull less the static one:
    the drag of the oscillating wind on the cable (quadratic in the air speed, so it bows the cable
    out on both half cycles, and a bowed cable pulls harder); ``pull_height_error`` is the settled
    mean pull over m k1, the PD loop's steady response to it; ``takeoff_transient`` is what the
    paper's hover window still holds of the take-off (its mean e_z minus the settled one)."""
    rows = []
    for r in sorted(cases, key=lambda r: r.wind_amplitude):
        if r.config != "tethered" or r.settled_window is None:
            continue
        pull = -float(r.mean_tether_force(r.settled_window)[2])
        settled_ez = float(r.settled_mean_error[2])
        hover_ez = float(r.hover_mean_error[2])
        rows.append({
            "wind_amplitude": r.wind_amplitude,
            "static_pull": static.pull,
            "static_height_error": static.height_error,
            "settled_pull": pull,
            "cable_drag_pull": pull - static.pull,
            "pull_height_error": -pull / static.m_k1,
            "settled_mean_e_z": settled_ez,
            "hover_mean_e_z": hover_ez,
            "takeoff_transient": hover_ez - settled_ez,
        })
    return rows


# ---- Fig. 5 -----------------------------------------------------------------------------------


@dataclass
class TetherShape:
    """The tether under a constant X wind after settling with the controller holding ``TARGET``."""

    wind_speed: float  # m/s
    nodes: np.ndarray  # (n, 3) m, anchor first, vehicle (last node) last
    max_speed_end: float  # m/s, largest node or vehicle speed over the last second (settling check)

    @property
    def last_node_height(self) -> float:
        return float(self.nodes[-1, 2])


def tether_shape(
    wind_speed: float,
    *,
    base_config: SimConfig | None = None,
    attitude: str | None = "geometric",
    n_nodes: int = FIG5_NODES,
    settle: float = FIG5_SETTLE,
    target: Sequence[float] = TARGET,
    start: Sequence[float] | None = None,
) -> TetherShape:
    """Hold ``target`` with the paper's controller in a constant X wind of ``wind_speed`` m/s for
    ``settle`` s and return the tether's nodes at the end.

    The run starts at ``start`` (default: the vehicle at the target, at rest, the tether in its
    static still-air shape), not from the ground: lifting the coiled tether off the ground at climb
    speed sets the nearly vertical chain whipping sideways, and in still or light air (nothing but
    the weak quadratic drag damps a taut chain's lateral modes; the axial damper does not) that
    motion lasts far longer than any reasonable settling time -- with the ``accurate`` integrator
    still ~30 m/s node speeds after 40 s at 0 m/s wind. From the hover every speed settles to
    below 0.05 m/s within 20 s (``max_speed_end`` reports it).
    """
    if start is None:
        start = target
    cfg = case_config("tethered", attitude, base_config).replace(tether={"n_nodes": int(n_nodes)})
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    h, integrator, substeps = kernel_settings(cfg)
    n_steps = max(int(round(settle / h)), 1)
    wind = sinusoidal_wind(0.0, mean=(float(wind_speed), 0.0, 0.0))
    state0 = sim.initial_state(np.asarray(start, dtype=float), params=p, n_nodes=n)
    states, _ = sim.run_baseline(state0, np.asarray(target, dtype=float), 0.0, h, n_steps, 1, p, c, wind,
                                 NO_GUSTS, n, integrator, substeps)
    last = max(int(round(1.0 / h)), 1)
    nf = n - 2
    tail = states[-last:]
    v_vehicle = np.linalg.norm(tail[:, P.S_VEL:P.S_VEL + 3], axis=1).max()
    if nf > 0:
        vn = tail[:, P.S_NODES + 3 * nf:P.S_NODES + 6 * nf].reshape(len(tail), nf, 3)
        v_nodes = np.linalg.norm(vn, axis=2).max()
    else:
        v_nodes = 0.0
    _, _, _, nodes = sim.tether_readout(states[-1], n_steps * h, p, wind, NO_GUSTS, n)
    return TetherShape(float(wind_speed), np.asarray(nodes).copy(), float(max(v_vehicle, v_nodes)))


# ---- the paper's claims -------------------------------------------------------------------------


def _strictly_increasing(values: Sequence[float]) -> bool:
    return all(b > a for a, b in zip(values, values[1:]))


def check_claims(cases: Sequence[CaseResult], shapes: Sequence[TetherShape]) -> dict[str, Any]:
    """The paper's three claims as booleans (computed, whatever they show).

    1. Tethered error below free error at every amplitude (Section 4 / conclusions), for each RMS
       (total, hover window and, when every case has one, settled window).
    2. Free-flight error grows with the amplitude ("the greater the disturbance amplitude is, the
       greater will be the control error for the free flight vehicle"), strictly, for each RMS.
    3. The last node (the vehicle end) lowers along Z_R as the constant wind grows (Fig. 5), strictly.
    """
    by = {(r.config, r.wind_amplitude): r for r in cases}
    amps = sorted({r.wind_amplitude for r in cases})
    out: dict[str, Any] = {}
    keys = ["rms_total", "rms_hover"]
    if cases and all(math.isfinite(r.rms_settled) for r in cases):
        keys.append("rms_settled")
    for key in keys:
        pairs = [(getattr(by[("free", a)], key), getattr(by[("tethered", a)], key)) for a in amps
                 if ("free", a) in by and ("tethered", a) in by]
        out.setdefault("tethered_below_free_every_amplitude", {})[key] = bool(
            pairs and all(te < fr for fr, te in pairs))
        free = [getattr(by[("free", a)], key) for a in amps if ("free", a) in by]
        out.setdefault("free_error_grows_with_amplitude", {})[key] = bool(len(free) > 1 and _strictly_increasing(free))
    heights = [s.last_node_height for s in sorted(shapes, key=lambda s: s.wind_speed)]
    out["last_node_lowers_as_wind_grows"] = bool(len(heights) > 1 and _strictly_increasing([-z for z in heights]))
    return out


# ---- figures ------------------------------------------------------------------------------------


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig4(cases: Sequence[CaseResult], path: Path) -> Path:
    """Fig. 4: eq 26 error against time, free versus tethered, one panel per amplitude."""
    plt = _pyplot()
    amps = sorted({r.wind_amplitude for r in cases})
    by = {(r.config, r.wind_amplitude): r for r in cases}
    ncol = 2 if len(amps) > 1 else 1
    nrow = int(math.ceil(len(amps) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.0 * ncol, 3.6 * nrow), sharex=True, squeeze=False)
    style = {"free": dict(color="tab:red", label="free flight"),
             "tethered": dict(color="tab:blue", label="tethered")}
    for ax, a in zip(axes.flat, amps):
        for conf in CONFIGS:
            r = by.get((conf, a))
            if r is None:
                continue
            paper = r.t <= r.duration + 1e-9  # Fig. 4 is the paper's run; the continuation is not drawn
            e = np.maximum(r.error_eq26[paper], 1e-5)
            ax.semilogy(r.t[paper], e, lw=1.1, **style[conf])
        r0 = by.get(("free", a)) or by.get(("tethered", a))
        w0, w1 = r0.hover_window
        ax.axvspan(w0, w1, color="0.9", zorder=0)
        ax.text(0.5 * (w0 + w1), 0.97, "hover window", transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=8, color="0.35")
        lines = [f"{conf}: RMS total {by[(conf, a)].rms_total:.3f} m, hover {by[(conf, a)].rms_hover:.3f} m"
                 for conf in CONFIGS if (conf, a) in by]
        ax.text(0.02, 0.03, "\n".join(lines), transform=ax.transAxes, fontsize=7.5, va="bottom",
                bbox=dict(facecolor="white", alpha=0.8, edgecolor="0.8"))
        ax.set_title(f"wind amplitude {a:g} m/s, {WIND_FREQUENCY:g} Hz along X")
        ax.set_ylabel("E(t) eq 26 [m]")
        ax.set_ylim(1e-4, 20.0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper center", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in list(axes.flat)[len(amps):]:
        ax.set_visible(False)
    fig.suptitle("Fig. 4: position error, hover at [0, 0, 10] m from the ground (log scale)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_rms_bars(cases: Sequence[CaseResult], path: Path) -> Path:
    """RMS per case (total, hover window and, if the runs have one, settled window), free versus
    tethered per amplitude."""
    plt = _pyplot()
    amps = sorted({r.wind_amplitude for r in cases})
    by = {(r.config, r.wind_amplitude): r for r in cases}
    h0, h1 = cases[0].hover_window
    panels = [("rms_total", f"whole run (t in [0, {cases[0].duration:g}] s)"),
              ("rms_hover", f"hover window t in [{h0:g}, {h1:g}] s")]
    if all(math.isfinite(r.rms_settled) for r in cases):
        w0, w1 = cases[0].settled_window
        panels.append(("rms_settled", f"settled window t in [{w0:g}, {w1:g}] s"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.0), squeeze=False)
    x = np.arange(len(amps))
    wdt = 0.38
    colors = {"free": "tab:red", "tethered": "tab:blue"}
    for ax, (key, title) in zip(axes[0], panels):
        for k, conf in enumerate(CONFIGS):
            vals = [getattr(by[(conf, a)], key) if (conf, a) in by else np.nan for a in amps]
            bars = ax.bar(x + (k - 0.5) * wdt, vals, wdt, color=colors[conf], label=conf)
            for b, v in zip(bars, vals):
                if np.isfinite(v):
                    ax.text(b.get_x() + b.get_width() / 2, v, f"{v:.3f}", ha="center", va="bottom", fontsize=7.5)
        ax.set_title(f"RMS error (eq 26), {title}")
        ax.set_xticks(x, [f"{a:g} m/s" for a in amps])
        ax.set_xlabel("wind amplitude")
        ax.set_ylabel("RMS [m]")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
        top = np.nanmax([getattr(r, key) for r in cases])
        if np.isfinite(top):
            ax.set_ylim(0, 1.15 * top)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_fig5(shapes: Sequence[TetherShape], path: Path) -> Path:
    """Fig. 5: the tether's nodes in the X-Z plane under constant X winds (left: true scale; right:
    X stretched so that the small horizontal offsets read)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 6.0), gridspec_kw={"width_ratios": [1, 1.4]})
    cmap = plt.get_cmap("viridis")
    shapes = sorted(shapes, key=lambda s: s.wind_speed)
    for ax in axes:
        for k, s in enumerate(shapes):
            col = cmap(k / max(len(shapes) - 1, 1))
            ax.plot(s.nodes[:, 0], s.nodes[:, 2], "-o", color=col, ms=5, lw=1.0,
                    label=f"{s.wind_speed:g} m/s: last node z = {s.last_node_height:.3f} m")
            ax.plot(s.nodes[-1, 0], s.nodes[-1, 2], "s", color=col, ms=10, mfc="none")
        ax.plot([TARGET[0]], [TARGET[2]], "k+", ms=12, label="target [0, 0, 10] m")
        ax.set_xlabel("X_R [m]")
        ax.set_ylabel("Z_R [m]")
        ax.grid(True, alpha=0.3)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set_title("true scale")
    axes[1].set_title("X stretched")
    axes[1].legend(fontsize=8, loc="lower right")
    n = len(shapes[0].nodes) if shapes else FIG5_NODES
    fig.suptitle(f"Fig. 5: tether geometry, {n} nodes, constant X wind, controller holding [0, 0, 10] m "
                 "(squares: the last node = the vehicle)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# ---- everything -------------------------------------------------------------------------------


@dataclass
class Reproduction:
    cases: list[CaseResult]
    shapes: list[TetherShape]
    claims: dict[str, Any]
    figures: list[str] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    static: StaticHover | None = None
    sag: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "cases": [r.summary() for r in self.cases],
            "claims": self.claims,
            "sag": {"static": None if self.static is None else self.static.to_dict(), "per_amplitude": self.sag},
            "figures": list(self.figures),
            "fig5": {
                "wind_speeds": [s.wind_speed for s in self.shapes],
                "last_node_height": [s.last_node_height for s in self.shapes],
                "max_speed_last_second": [s.max_speed_end for s in self.shapes],
                "nodes": [s.nodes.tolist() for s in self.shapes],
            },
            "settings": self.settings,
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)


def reproduce(
    out_dir: str | Path = "out/reproduce",
    *,
    attitude: str | None = "geometric",
    config: SimConfig | str | Path | None = None,
    duration: float = DURATION,
    hover_window: tuple[float, float] | None = HOVER_WINDOW,
    settled_window: tuple[float, float] | None = SETTLED_WINDOW,
    amplitudes: Sequence[float] = AMPLITUDES,
    fig5_wind_speeds: Sequence[float] = FIG5_WIND_SPEEDS,
    fig5_settle: float = FIG5_SETTLE,
    figures: bool = True,
) -> Reproduction:
    """All 8 cases (free/tethered x amplitudes; the paper's ``duration``, continued to the end of
    ``settled_window`` unless it is None), the Fig. 5 shapes, the claims, the sag budget and the figures."""
    base = load_config(config) if isinstance(config, (str, Path)) else config
    cases = [run_case(conf, a, attitude=attitude, base_config=base, duration=duration, hover_window=hover_window,
                      settled_window=settled_window)
             for conf in CONFIGS for a in amplitudes]
    shapes = [tether_shape(v, base_config=base, attitude=attitude, settle=fig5_settle) for v in fig5_wind_speeds]
    claims = check_claims(cases, shapes)
    static = static_hover(base)
    paths: list[str] = []
    if figures:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths.append(str(plot_fig4(cases, out / "fig4_error.png")))
        paths.append(str(plot_rms_bars(cases, out / "fig4_rms_bars.png")))
        paths.append(str(plot_fig5(shapes, out / "fig5_tether_geometry.png")))
    settings = {
        "target": list(TARGET),
        "start": list(START),
        "duration": duration,
        "run_length": float(cases[0].t[-1]) if cases else None,
        "sim_dt": float(cases[0].t[1] - cases[0].t[0]) if cases and len(cases[0].t) > 1 else None,
        "controller_every_step": True,
        "wind": f"X sinusoid, {WIND_FREQUENCY:g} Hz, phase 0",
        "hover_window": list(cases[0].hover_window) if cases else None,
        "settled_window": list(settled_window) if settled_window is not None else None,
        "attitude": cases[0].attitude if cases else attitude,
        "integrator": cases[0].integrator if cases else None,
        "fig5_nodes": FIG5_NODES,
        "fig5_settle": fig5_settle,
    }
    return Reproduction(cases, shapes, claims, paths, settings, static, sag_budget(cases, static))


def _settling_blocks(r: CaseResult) -> list[tuple[float, float]]:
    """The hover window, then windows as long as the settled one, back to back from the paper's
    run's end up to the settled window (the first one shorter where the gap is not a whole number)."""
    w0, w1 = r.settled_window
    width = w1 - w0
    k = max(math.ceil((w0 - r.hover_window[1]) / width - 1e-9), 0)
    edges = [max(w0 - j * width, r.hover_window[1]) for j in range(k, -1, -1)]
    return [r.hover_window, *zip(edges, edges[1:]), (w0, w1)]


def format_table(rep: Reproduction) -> str:
    """Plain-text report: RMS per case in the paper's and the settled window, how the tethered hover
    settles, the Fig. 5 heights, the claims with the sag budget, and the figure paths."""
    lines = []
    s = rep.settings
    w = rep.cases[0].hover_window if rep.cases else (float("nan"),) * 2
    lines.append(f"Section 4 runs: [0,0,0] -> [0,0,10] m, {s.get('duration')} s at {s.get('sim_dt'):.4g} s, "
                 f"X wind A sin(2 pi {WIND_FREQUENCY:g} t), attitude {s.get('attitude')}, "
                 f"integrator {s.get('integrator')}")
    lines.append(f"RMS of eq 26: total = t in [0, {rep.cases[0].duration:g}] s, hover = t in [{w[0]:g}, {w[1]:g}] s")
    lines.append("")
    lines.append(f"{'config':<10}{'A [m/s]':>9}{'RMS total [m]':>15}{'RMS hover [m]':>15}"
                 f"{'hover about mean [m]':>22}{'mean e_z hover [m]':>20}{'settled by [s]':>16}")
    for r in rep.cases:
        lines.append(f"{r.config:<10}{r.wind_amplitude:>9g}{r.rms_total:>15.4f}{r.rms_hover:>15.4f}"
                     f"{r.rms_hover_about_mean:>22.4f}{r.hover_mean_error[2]:>20.4f}{r.climb_settling_time:>16.2f}")
    lines.append("  (hover about mean: eq 26 RMS of the error minus its hover-window mean, i.e. the oscillation; "
                 "settled by: |e_z - e_z(end)| < 2 % of the climb from then on)")
    if s.get("integrator") == "fixed" and any(r.config == "tethered" for r in rep.cases):
        lines.append("  note: the fixed 2 ms step (--fast) is not converged in the tethered hover; "
                     "drop --fast for the accurate integrator")
    settled = [r for r in rep.cases if r.settled_window is not None]
    if settled:
        sw = settled[0].settled_window
        lines.append("")
        lines.append(f"Settled hover: the same runs continued to {sw[1]:g} s, window t in [{sw[0]:g}, {sw[1]:g}] s "
                     "(the take-off has settled; scenarios.SETTLED_WINDOW)")
        lines.append(f"{'config':<10}{'A [m/s]':>9}{'RMS settled [m]':>17}{'settled about mean [m]':>24}"
                     f"{'mean e_z settled [m]':>22}")
        for r in settled:
            lines.append(f"{r.config:<10}{r.wind_amplitude:>9g}{r.rms_settled:>17.4f}"
                         f"{r.rms_settled_about_mean:>24.4f}{r.settled_mean_error[2]:>22.4f}")
        tethered = [r for r in settled if r.config == "tethered"]
        if tethered:
            blocks = _settling_blocks(tethered[0])
            lines.append("Tethered mean e_z [m] as the take-off transient settles, t in:")
            lines.append(f"{'A [m/s]':>9}" + "".join(f"{f'[{a:g}, {b:g}] s':>14}" for a, b in blocks))
            for r in tethered:
                lines.append(f"{r.wind_amplitude:>9g}" + "".join(f"{r.mean_error(b)[2]:>14.4f}" for b in blocks))
    lines.append("")
    lines.append(f"Fig. 5 ({FIG5_NODES} nodes, constant X wind, after {s.get('fig5_settle')} s holding [0,0,10]):")
    lines.append(f"{'wind [m/s]':>11}{'last node z [m]':>17}{'last node x [m]':>17}{'max speed last 1 s':>20}")
    for sh in rep.shapes:
        lines.append(f"{sh.wind_speed:>11g}{sh.last_node_height:>17.4f}{sh.nodes[-1, 0]:>17.4f}"
                     f"{sh.max_speed_end:>20.2e}")
    lines.append("")
    lines.append("The paper's claims (computed):")
    c = rep.claims
    keys = list(c["tethered_below_free_every_amplitude"])
    for key in keys:
        lines.append(f"  tethered error below free at every amplitude ({key}): "
                     f"{c['tethered_below_free_every_amplitude'][key]}")
    if rep.static is not None:
        st = rep.static
        lines.append("    why the tethered vehicle hangs low: a PD height loop (no integral action) holds "
                     f"e_z = F_t,z / (m k1), m k1 = {st.m_k1:.3f} N/m;")
        lines.append(f"    static tether in still air at the hover: tension at the vehicle {st.tension:.3f} N "
                     f"+ half an element's weight {st.half_element_weight:.3f} N")
        lines.append(f"    = {st.pull:.3f} N down -> predicted e_z = {st.height_error:.4f} m. "
                     "Settled window per amplitude (pulls downward, N):")
        if rep.sag:
            lines.append(f"    {'A [m/s]':>7}{'static pull':>13}{'mean pull':>11}{'cable drag':>12}"
                         f"{'pull/(m k1) [m]':>17}{'mean e_z [m]':>14}{'e_z hover window [m]':>22}"
                         f"{'take-off left [m]':>19}")
            for row in rep.sag:
                lines.append(f"    {row['wind_amplitude']:>7g}{row['static_pull']:>13.3f}{row['settled_pull']:>11.3f}"
                             f"{row['cable_drag_pull']:>12.3f}{row['pull_height_error']:>17.4f}"
                             f"{row['settled_mean_e_z']:>14.4f}{row['hover_mean_e_z']:>22.4f}"
                             f"{row['takeoff_transient']:>19.4f}")
            lines.append("    (cable drag: settled mean pull less the static one, the oscillating wind's drag on the "
                         "cable; take-off left: the hover window's mean e_z less the settled one)")
    for key in keys:
        lines.append(f"  free-flight error grows with amplitude ({key}): {c['free_error_grows_with_amplitude'][key]}")
    lines.append(f"  last node lowers as the wind grows (Fig. 5): {c['last_node_lowers_as_wind_grows']}")
    if rep.figures:
        lines.append("")
        lines.append("Figures:")
        lines.extend(f"  {f}" for f in rep.figures)
    return "\n".join(lines)
