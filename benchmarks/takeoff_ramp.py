"""How fast the winch take-off may climb: the set-point ramp's speed (``tmav_gym.control.ramp``) on
the validation take-offs.

    python -m benchmarks.takeoff_ramp [--episodes 100]

paper+I+FF with the length law and with the tension law on the drum, without a ramp and with the
reference moving to the target at each of ``SPEEDS`` (m/s), on the VALIDATION seeds of the winch
take-off (``train_ppo.VALIDATION_SEED``, never the test seeds of ``tmav evaluate``). Per row: the
mean RMS of eq 26, the failure rate, the largest tension at the vehicle per episode (the mean over
the episodes and the worst), the same at the drum, the share of steps with a slack top element
and the mean height error. ``control.ramp.DEFAULT_SPEED`` is the speed with the lowest mean peak
at the vehicle under the tension law.
"""

from __future__ import annotations

import argparse

from agents.evaluate import play_episodes, task_episode
from agents.policy import WinchLawPolicy
from agents.train_ppo import VALIDATION_SEED

SPEEDS = (1.0, 1.5, 1.9)  # m/s: half, three quarters and nearly all of the drum's 2 m/s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    args = ap.parse_args(argv)
    print(f"winch take-off, {args.episodes} validation episodes; tension (N): mean of the episodes' peaks (worst)")
    print(f"{'drum law':<10}{'ramp (m/s)':>11}{'RMS (m)':>9}{'fail':>6}{'T vehicle':>18}{'T drum':>9}"
          f"{'slack':>7}{'e_z (m)':>9}")
    for law in ("length", "tension"):
        for speed in (None, *SPEEDS):
            policy = WinchLawPolicy("paper+I+FF", law, speed)
            ep = play_episodes(policy, "tethered", task_episode(policy, "winch_takeoff"), VALIDATION_SEED,
                               args.episodes)
            ramp = "-" if speed is None else f"{speed:g}"
            vehicle = f"{ep.tension_max.mean():.0f} ({ep.tension_max.max():.0f})"
            print(f"{law:<10}{ramp:>11}{ep.rms.mean():>9.4f}{100 * ep.failed.mean():>5.0f}%{vehicle:>18}"
                  f"{ep.anchor_tension_max.mean():>9.0f}{100 * ep.slack.mean():>6.1f}%{ep.height_error.mean():>9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
