"""tmav-gym: a tethered octocopter hovering in wind (physics, the paper's controller, a Gymnasium env).

Importing the package registers the Gymnasium ids ``TetheredHover-v0`` and ``FreeHover-v0``
(``tethered=False``), and the tasks of :data:`TASKS`, each free and tethered
(``TetheredWindRejection-v0`` / ``FreeWindRejection-v0``, ``TetheredTurbulence-v0`` /
``FreeTurbulence-v0``, ``TetheredRecovery-v0`` / ``FreeRecovery-v0``) and the winch tasks of
:data:`WINCH_TASKS` (``TetheredWinchTakeoff-v0``, ``TetheredWinchReach-v0``,
``TetheredWinchWindRejection-v0``; see the Tasks section of :class:`tmav_gym.envs.TetheredHoverEnv`), so ``gymnasium.make("TetheredHover-v0")`` works after
``import tmav_gym`` and ``gymnasium.make("tmav_gym:TetheredHover-v0")`` works without it
(Gymnasium imports the module named before the colon). Every id has a ``vector_entry_point``:
``gymnasium.make_vec("TetheredHover-v0", num_envs=N, vectorization_mode="vector_entry_point")``
gives the batched :class:`tmav_gym.envs.TetheredHoverVectorEnv`. Nothing heavy (numba, the
kernels) is imported until an env is made.
"""

from typing import Any

__version__ = "0.1.0"

# The tasks' keywords (on top of the env's defaults; keywords given to make override them): the
# wind tasks start at rest (zero start noise) at a target drawn per episode within the tether's
# reach (the farthest, 4 m aside at 9 m height, is 9.85 m from the anchor; L = 10 m).
_TASK_TARGETS = {"height": (8.0, 9.0), "radius": 4.0}
_AT_REST = {"start_position_noise": 0.0, "start_velocity_noise": 0.0}
TASKS: dict[str, dict[str, Any]] = {
    "wind_rejection": {**_AT_REST, "target_range": _TASK_TARGETS,
                       "wind": {"type": "random", "mean_speed": (0.0, 5.0)}, "turbulence": "moderate"},
    "turbulence": {**_AT_REST, "target_range": _TASK_TARGETS,
                   "wind": {"type": "random", "frequency": (0.2, 2.0), "mean_speed": (0.0, 5.0)},
                   "turbulence": "severe"},
    "recovery": {"wind": "none"},
}
_TASK_ID_NAMES = {"wind_rejection": "WindRejection", "turbulence": "Turbulence", "recovery": "Recovery"}

# Tasks that need the ground winch (``winch=True``; tethered only): the take-off from the anchor with
# the cable paid out as the vehicle climbs (the shortest length, 3 m, lies on the ground at the
# start), hover at targets beyond the fixed tether's 10 m reach (up to 21.5 m from the anchor), and
# the wind-rejection task's episodes (the same seeds give the same ones as TetheredWindRejection-v0)
# with the drum under control.
WINCH_TASKS: dict[str, dict[str, Any]] = {
    "winch_takeoff": {"winch": True, "start": "takeoff", "episode_seconds": 15.0},
    "winch_reach": {**TASKS["wind_rejection"], "winch": True, "target_range": {"height": (12.0, 20.0), "radius": 8.0}},
    "winch_wind_rejection": {**TASKS["wind_rejection"], "winch": True},
}
_WINCH_TASK_IDS = {"winch_takeoff": "TetheredWinchTakeoff-v0", "winch_reach": "TetheredWinchReach-v0",
                   "winch_wind_rejection": "TetheredWinchWindRejection-v0"}


def task_id(task: str, tethered: bool) -> str:
    """The Gymnasium id of ``task`` (a key of :data:`TASKS`), e.g. ``TetheredWindRejection-v0``."""
    return f"{'Tethered' if tethered else 'Free'}{_TASK_ID_NAMES[task]}-v0"


TASK_IDS = tuple(task_id(task, tethered) for task in TASKS for tethered in (True, False))
WINCH_TASK_IDS = tuple(_WINCH_TASK_IDS.values())
ENV_IDS = ("TetheredHover-v0", "FreeHover-v0", *TASK_IDS, *WINCH_TASK_IDS)


def _id_kwargs() -> dict[str, dict[str, Any]]:
    kwargs: dict[str, dict[str, Any]] = {"TetheredHover-v0": {}, "FreeHover-v0": {"tethered": False}}
    for task, task_kwargs in TASKS.items():
        kwargs[task_id(task, True)] = dict(task_kwargs)
        kwargs[task_id(task, False)] = {**task_kwargs, "tethered": False}
    for task, task_kwargs in WINCH_TASKS.items():
        kwargs[_WINCH_TASK_IDS[task]] = dict(task_kwargs)
    return kwargs


def register_envs() -> None:
    """Register every id of ``ENV_IDS`` with Gymnasium (idempotent).

    Also the ``gymnasium.envs`` entry point declared in pyproject (Gymnasium 1.x no longer loads
    entry-point plugins by itself, hence the call on import below).
    """
    from gymnasium.envs.registration import register, registry

    entry = "tmav_gym.envs.tethered_hover:TetheredHoverEnv"
    vector_entry = "tmav_gym.envs.vector:TetheredHoverVectorEnv"
    for env_id, kwargs in _id_kwargs().items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=entry,
            vector_entry_point=vector_entry,
            kwargs=kwargs,
            # the env truncates itself at episode_seconds (no TimeLimit wrapper, so that
            # episode_seconds / ctrl_dt keywords stay consistent)
            max_episode_steps=None,
        )


try:  # gymnasium is a dependency; keep the package importable without it all the same
    register_envs()
except ImportError:  # pragma: no cover
    pass
