"""How much lower than the paper's controller does a model-predictive recovery get in free flight,
and what stops it?

    python -m benchmarks.free_flight_mpc [--episodes 100]

``benchmarks.free_flight_bound`` solves the best open-loop recovery on linear models;
``benchmarks.free_flight_tuning`` retunes linear laws on the real env. This one closes the loop
with the optimum: at every control step, for each horizontal axis, a receding-horizon controller
solves the box-constrained least-squares problem of the bound's attitude-lag model
(``scipy.optimize.lsq_linear``) from the state it reads off the observation, and applies the first
commanded acceleration:

    min  sum_k e_k^2 + w_T^2 (e_H^2 + e_dot_H^2) + lambda^2 sum_k (u_k - u_{k-1})^2
    over |u_k| <= a_lim / sqrt(2)      (a square inside the tilt limit, so the norm clip keeps
                                        the direction), horizon H = 1 s of 0.02 s steps

The state [e, e_dot, a, a_dot] of an axis comes from the observation
(``acceleration_and_jerk``, with |T| the last command). lambda (the smoothing of the command)
is chosen on the validation seeds and the result is reported on the test seeds of ``tmav
evaluate`` beside the paper's law, with the vehicle's attitude loop (geometric, through the rotor
limits) and with the ideal attitude (``attitude="ideal"``: Z_B follows the command at once; the
model is then the double integrator). The height loop is the tuning benchmark's stiff PD, its
acceleration clipped to +-3 m/s^2 (the rotors need headroom for the attitude torques); after
``agents.headroom.WINDOW`` the PD law of the tuning benchmark takes over (the recovery is over by then). About
4 minutes.
"""

from __future__ import annotations

from agents.headroom import mean_rms, mpc_law
from agents.train_ppo import TEST_SEED, VALIDATION_SEED
from benchmarks.free_flight_tuning import episodes_argument
from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv

LAMBDAS = (0.1, 0.3, 0.6, 1.0)  # s^2, lambda: a change of command (m/s^2) against position error (m)


def main() -> None:
    n = episodes_argument(__doc__)
    cfg = SimConfig()
    lag = (cfg.attitude.bandwidth, cfg.attitude.damping_ratio)

    def env(mode: str, attitude: str) -> TetheredHoverVectorEnv:
        return TetheredHoverVectorEnv(num_envs=n, action_mode=mode, tethered=False, wind="random", attitude=attitude)

    print(f"free flight, random winds, {n} episodes; mean episode RMS error (m)")
    print("validation seeds, the vehicle's attitude loop:")
    scores = {}
    for lam in LAMBDAS:
        law = mpc_law(cfg, n, lag, lam)
        scores[lam] = mean_rms(env("direct", "geometric"), VALIDATION_SEED, law)
        print(f"  predictive, lambda {lam:<4g} {scores[lam]:.4f}  (largest body tilt {law.max_tilt_deg:.0f} deg)")
    best = min(scores, key=scores.get)
    print(f"test seeds (the episodes of tmav evaluate's random winds), lambda {best:g} chosen on validation:")
    for attitude, model, lam in (("geometric", lag, best), ("ideal", None, 0.0)):
        paper = mean_rms(env("residual", attitude), TEST_SEED)
        mpc = mean_rms(env("direct", attitude), TEST_SEED, mpc_law(cfg, n, model, lam))
        print(f"  {attitude} attitude: the paper's law {paper:.4f}, predictive (lambda {lam:g}) {mpc:.4f}"
              f"  ({100 * (1 - mpc / paper):+.1f} % below the paper's)")


if __name__ == "__main__":
    main()
