"""Learning environments over the batched engine: Gymnasium and PettingZoo (docs/learning.md).

Importing this package registers ``uavform/Formation-v0`` with Gymnasium (nothing else):
``gymnasium.make("uavform/Formation-v0", scenario="paper")`` then gives a
:class:`FormationEnv` and ``gymnasium.make_vec("uavform/Formation-v0", num_envs=B)`` a
:class:`FormationVectorEnv`; :func:`parallel_env` gives the PettingZoo environment with one
agent per UAV. ``gymnasium.make("uavform.envs:uavform/Formation-v0")`` imports it on the way.
Needs the ``learn`` extra (``pip install 'uavform[learn]'``).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - exercised without the extra only
    raise ImportError(
        "the learning environments need Gymnasium and PettingZoo: pip install 'uavform[learn]'"
    ) from exc

from uavform.envs.config import EnvConfig, EpisodeDraws, env_config
from uavform.envs.formation import FormationEnv
from uavform.envs.observation import Features
from uavform.envs.reward import TERMS, Weights
from uavform.envs.vector import FormationVectorEnv, make_vector_env

__all__ = [
    "ENV_ID",
    "TERMS",
    "EnvConfig",
    "EpisodeDraws",
    "Features",
    "FormationEnv",
    "FormationVectorEnv",
    "Weights",
    "env_config",
    "make_vector_env",
    "parallel_env",
    "register_envs",
]

#: The Gymnasium id of the formation task.
ENV_ID = "uavform/Formation-v0"


def register_envs() -> None:
    """Register ``uavform/Formation-v0`` with Gymnasium (again: nothing happens)."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="uavform.envs.formation:FormationEnv",
        vector_entry_point="uavform.envs.vector:make_vector_env",
    )


def parallel_env(scenario: object = "paper", **options: object):  # type: ignore[no-untyped-def]
    """The PettingZoo ``ParallelEnv`` of the formation task, one agent per UAV (see
    :class:`uavform.envs.parallel.FormationParallelEnv`; needs PettingZoo)."""
    try:
        from uavform.envs.parallel import parallel_env as make
    except ImportError as exc:
        if "pettingzoo" not in str(exc):
            raise
        raise ImportError(
            "the PettingZoo environment needs PettingZoo: pip install 'uavform[learn]'"
        ) from exc
    return make(scenario, **options)


register_envs()
