"""tmav-gym: a tethered octocopter hovering in wind (physics, the paper's controller, a Gymnasium env).

Importing the package registers the Gymnasium ids ``TetheredHover-v0`` and ``FreeHover-v0``
(``tethered=False``), so ``gymnasium.make("TetheredHover-v0")`` works after ``import tmav_gym``
and ``gymnasium.make("tmav_gym:TetheredHover-v0")`` works without it (Gymnasium imports the
module named before the colon). Both ids have a ``vector_entry_point``:
``gymnasium.make_vec("TetheredHover-v0", num_envs=N, vectorization_mode="vector_entry_point")``
gives the batched :class:`tmav_gym.envs.TetheredHoverVectorEnv`. Nothing heavy (numba, the
kernels) is imported until an env is made.
"""

__version__ = "0.1.0"

ENV_IDS = ("TetheredHover-v0", "FreeHover-v0")


def register_envs() -> None:
    """Register ``TetheredHover-v0`` and ``FreeHover-v0`` with Gymnasium (idempotent).

    Also the ``gymnasium.envs`` entry point declared in pyproject (Gymnasium 1.x no longer loads
    entry-point plugins by itself, hence the call on import below).
    """
    from gymnasium.envs.registration import register, registry

    entry = "tmav_gym.envs.tethered_hover:TetheredHoverEnv"
    vector_entry = "tmav_gym.envs.vector:TetheredHoverVectorEnv"
    for env_id, kwargs in (("TetheredHover-v0", {}), ("FreeHover-v0", {"tethered": False})):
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
