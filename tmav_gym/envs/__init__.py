"""Gymnasium envs of the tethered octocopter: single (:class:`TetheredHoverEnv`), batched
(:class:`TetheredHoverVectorEnv`, a Gymnasium ``VectorEnv``; :class:`TetheredHoverSB3VecEnv`,
a stable-baselines3 ``VecEnv``), the paper's controller as a policy (:class:`BaselinePolicy`) and
wind specifications (:mod:`tmav_gym.envs.wind`).

``TetheredHoverSB3VecEnv`` imports stable-baselines3 (and torch) only when first accessed.
"""

from .baseline import BaselinePolicy
from .tethered_hover import DEFAULTS, SENSOR_NOISE_DEFAULTS, TetheredHoverEnv
from .vector import TetheredHoverVectorEnv
from .wind import DrydenWind, NoWind, RandomSinusoidWind, SinusoidWind, make_wind, paper_wind

__all__ = [
    "DEFAULTS",
    "SENSOR_NOISE_DEFAULTS",
    "BaselinePolicy",
    "DrydenWind",
    "NoWind",
    "RandomSinusoidWind",
    "SinusoidWind",
    "TetheredHoverEnv",
    "TetheredHoverSB3VecEnv",
    "TetheredHoverVectorEnv",
    "make_wind",
    "paper_wind",
]


def __getattr__(name):
    if name == "TetheredHoverSB3VecEnv":
        from .sb3_vec import TetheredHoverSB3VecEnv

        return TetheredHoverSB3VecEnv
    raise AttributeError(f"module 'tmav_gym.envs' has no attribute {name!r}")
