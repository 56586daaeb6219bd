"""How much lower than the paper's controller does a retuned linear law get in free flight?

    python -m benchmarks.free_flight_tuning [--episodes 100]

The classical side of "can learning beat the controller in free flight?": two families of linear
position laws, each under the paper's saturations (the env's direct mode applies f_min, f_max and
phi_max to every command), on the env's random winds and start offsets:

* the paper's law (eqs 18-25) with other design targets M_p, t_p (``[controller]`` overshoot and
  peak_time), played as the zero residual;
* a PD law on the acceleration: a_xy = -kp e_xy - kd v_xy, its norm clipped to 0.98 g tan(phi_max),
  with a stiff height loop a_z = -40 e_z - 8 v_z clipped to [-0.7 g, 8 m/s^2]; thrust vector
  T = m (a_x, a_y, g + a_z). (A stiff height loop is free: the thrust magnitude has no lag.)

Each family's gains are chosen on the validation seeds (``train_ppo.VALIDATION_SEED``) and the
chosen law is then reported on the test seeds of ``tmav evaluate`` (``train_ppo.TEST_SEED``),
beside the paper's law on the same episodes. About 2 minutes.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from agents.train_ppo import TEST_SEED, VALIDATION_SEED
from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv

DESIGNS = [(mp, tp) for mp in (0.02, 0.05, 0.1, 0.2) for tp in (1.2, 1.4, 1.6, 1.8, 2.0)]  # (M_p, t_p s)
PD_GAINS = [(2.6, 2.5), (4.0, 3.0), (6.0, 4.0), (9.0, 5.0), (12.0, 6.0)]  # (kp 1/s^2, kd 1/s)
KP_Z, KD_Z = 40.0, 8.0  # 1/s^2, 1/s: the height loop of the PD law


def mean_rms(env: TetheredHoverVectorEnv, seed: int, thrust=None) -> float:
    """Mean episode RMS error (eq 26) of one episode per env from seeds seed.. ; ``thrust``: a function
    of the observations giving thrust vectors (direct mode), or None for the zero residual."""
    n = env.num_envs
    obs, _ = env.reset(seed=seed)
    rms = np.full(n, np.nan)
    zeros = np.zeros((n, 3))
    while np.isnan(rms).any():
        action = zeros if thrust is None else env.thrust_to_action(thrust(obs.astype(np.float64)))
        obs, _, terminated, truncated, info = env.step(action)
        done = (terminated | truncated) & np.isnan(rms)
        rms[done] = info["episode_rms_error"][done]
    return float(rms.mean())


def pd_law(kp: float, kd: float, cfg: SimConfig):
    m, g = cfg.vehicle.mass, cfg.vehicle.gravity
    a_max = 0.98 * g * math.tan(math.radians(cfg.controller.phi_max_deg))

    def thrust(obs: np.ndarray) -> np.ndarray:
        e, v = obs[:, 0:3], obs[:, 3:6]
        a_xy = -kp * e[:, :2] - kd * v[:, :2]
        norm = np.linalg.norm(a_xy, axis=1, keepdims=True)
        a_xy *= np.minimum(1.0, a_max / np.maximum(norm, 1e-12))
        a_z = np.clip(-KP_Z * e[:, 2] - KD_Z * v[:, 2], -0.7 * g, 8.0)
        return m * np.column_stack([a_xy, g + a_z])

    return thrust


def episodes_argument(doc: str) -> int:
    """``--episodes N`` (default 100) from the command line of a free-flight benchmark described by ``doc``."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    return ap.parse_args().episodes


def main() -> None:
    n = episodes_argument(__doc__)
    cfg = SimConfig()
    paper = (cfg.controller.overshoot, cfg.controller.peak_time)  # the paper's design (0.02, 2 s)
    common = {"tethered": False, "wind": "random"}

    def paper_env(mp: float, tp: float) -> TetheredHoverVectorEnv:
        return TetheredHoverVectorEnv(num_envs=n, action_mode="residual",
                                      config={"controller": {"overshoot": mp, "peak_time": tp}}, **common)

    direct = TetheredHoverVectorEnv(num_envs=n, action_mode="direct", **common)
    designs = {d: mean_rms(paper_env(*d), VALIDATION_SEED) for d in DESIGNS}  # the paper's among them
    print(f"free flight, random winds, {n} episodes; mean episode RMS error (m)")
    print(f"validation seeds: the paper's law (M_p {paper[0]:g}, t_p {paper[1]:g} s) {designs[paper]:.4f}")
    pds = {k: mean_rms(direct, VALIDATION_SEED, pd_law(*k, cfg)) for k in PD_GAINS}
    for (mp, tp), r in designs.items():
        print(f"  paper's law, M_p {mp:<4g} t_p {tp:<3g} s   {r:.4f}")
    for (kp, kd), r in pds.items():
        print(f"  PD on acceleration, kp {kp:<4g} kd {kd:<3g}  {r:.4f}")
    best_design = min(designs, key=designs.get)
    best_pd = min(pds, key=pds.get)
    paper_test = mean_rms(paper_env(*paper), TEST_SEED)
    design_test = mean_rms(paper_env(*best_design), TEST_SEED)
    pd_test = mean_rms(direct, TEST_SEED, pd_law(*best_pd, cfg))
    print("test seeds (the episodes of tmav evaluate's random winds), gains chosen on validation:")
    print(f"  the paper's law                               {paper_test:.4f}")
    for name, r in ((f"paper's law, M_p {best_design[0]:g}, t_p {best_design[1]:g} s", design_test),
                    (f"PD on acceleration, kp {best_pd[0]:g}, kd {best_pd[1]:g}", pd_test)):
        print(f"  {name:45s} {r:.4f}  ({100 * (1 - r / paper_test):+.1f} % below the paper's)")


if __name__ == "__main__":
    main()
