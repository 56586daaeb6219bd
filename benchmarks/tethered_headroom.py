"""How far a classical controller gets on the wind tasks: the headroom a learned policy has over paper+I+FF.

    python -m benchmarks.tethered_headroom [--episodes 100] [--task wind_rejection]

1. paper+I+FF's gains re-tuned on the VALIDATION seeds (``train_ppo.VALIDATION_SEED``) of the
   tethered task: the design targets of its pole pair (overshoot M_p, peak time t_p) and its
   integral pole (``integral_pole_ratio``) over a grid; the best mean RMS is chosen there.
2. The chosen gains, the shipped paper+I+FF and a bound that knows the wind (the frame drag of
   eq 7 at the vehicle's true wind cancelled with the tether's pull: an anemometer and the drag
   model, which no policy here has) on the TEST seeds of ``tmav evaluate`` (``TASK_SEED``), on
   the wind-rejection and the turbulence task.
Prints one line per controller and task (mean RMS, 95 % CI, thrust, saturation). The gains chosen
with the default ``--task wind_rejection`` are ``agents.policy.TUNED_IFF_GAINS``, the baseline
``paper+I+FF-tuned`` of ``tmav evaluate --policies``.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from agents.evaluate import TASK_SEED, play_episodes, summarise
from agents.policy import IntegralFeedforwardPolicy
from agents.train_ppo import VALIDATION_SEED
from tmav_gym import TASKS

OVERSHOOTS = (0.02, 0.05, 0.1, 0.2)
PEAK_TIMES = (0.6, 0.8, 1.0, 1.4, 2.0)  # s; the shipped 2 s
POLE_RATIOS = (0.25, 0.5, 1.0)


class WindKnownPolicy(IntegralFeedforwardPolicy):
    """paper+I+FF that also cancels the frame's wind drag at the true wind (a bound, not a sensor set)."""

    def act(self, vec_env, obs, dones=None):
        from tmav_gym.physics.vehicle import frame_drag

        if dones is not None and dones.any():
            self.ctrl.reset(dones)
        p = vec_env.settings.p
        wind = vec_env.last_info["wind"]  # at the vehicle, this observation's time
        vel = np.asarray(obs, dtype=np.float64)[:, self.ctrl.i_vel:self.ctrl.i_vel + 3]
        drag = np.array([frame_drag(v, w, p) for v, w in zip(vel, wind)])
        return self.ctrl.actions(obs, drag)


def score(policy, task: str, seed: int, episodes: int) -> dict:
    ep = play_episodes(policy, "tethered", TASKS[task], seed, episodes)
    return {**summarise(ep.rms, ep.failed), "thrust_mean": float(np.mean(ep.thrust_mean)),
            "saturation": float(np.mean(ep.saturation))}


def line(name: str, task: str, r: dict) -> str:
    return (f"{name:<46}{task:<16}{r['rms_mean']:.4f} ± {r['rms_ci95']:.4f} m  p90 {r['rms_p90']:.4f}  "
            f"fail {100 * r['failure_rate']:.0f}%  {r['thrust_mean']:.2f} N  sat {100 * r['saturation']:.1f}%")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--task", default="wind_rejection", choices=[t for t in TASKS if t != "recovery"],
                    help="the task the gains are tuned on (validation seeds)")
    args = ap.parse_args(argv)
    best = None
    print(f"validation seeds ({VALIDATION_SEED}, {args.episodes} episodes), tethered {args.task}:")
    for mp, tp, ratio in itertools.product(OVERSHOOTS, PEAK_TIMES, POLE_RATIOS):
        gains = {"overshoot": mp, "peak_time_s": tp, "integral_pole_ratio": ratio}
        r = score(IntegralFeedforwardPolicy("tuned", **gains), args.task, VALIDATION_SEED, args.episodes)
        print(line(f"M_p {mp} t_p {tp} p/w_n {ratio}", args.task, r), flush=True)
        if r["failure_rate"] == 0 and (best is None or r["rms_mean"] < best[1]["rms_mean"]):
            best = (gains, r)
    gains = best[0]
    print(f"\nchosen on validation: {gains}\ntest seeds ({TASK_SEED}, {args.episodes} episodes):")
    for name, policy in (("paper+I+FF", IntegralFeedforwardPolicy()),
                         (f"paper+I+FF re-tuned {gains}", IntegralFeedforwardPolicy("tuned", **gains)),
                         ("paper+I+FF + wind drag known (bound)", WindKnownPolicy("wind")),
                         ("re-tuned + wind drag known (bound)", WindKnownPolicy("wind", **gains))):
        for task in ("wind_rejection", "turbulence"):
            print(line(name, task, score(policy, task, TASK_SEED, args.episodes)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
