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

from agents.headroom import mean_rms, pd_law
from agents.train_ppo import TEST_SEED, VALIDATION_SEED
from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv

DESIGNS = [(mp, tp) for mp in (0.02, 0.05, 0.1, 0.2) for tp in (1.2, 1.4, 1.6, 1.8, 2.0)]  # (M_p, t_p s)
PD_GAINS = [(2.6, 2.5), (4.0, 3.0), (6.0, 4.0), (9.0, 5.0), (12.0, 6.0)]  # (kp 1/s^2, kd 1/s)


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
