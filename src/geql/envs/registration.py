"""The table of geql's Gymnasium environment ids and the function that registers them.

To add an environment, append one :class:`EnvEntry` to ``ENV_ENTRIES``. :func:`register_envs` is
idempotent: ids already in ``gymnasium.registry`` (from an earlier call, or registered by the user)
are left untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from geql.envs.minatar import register_minatar


@dataclass(frozen=True)
class EnvEntry:
    """One registered environment: its id, ``"module:Class"`` entry point and ``gym.make`` defaults.

    ``max_episode_steps`` adds a ``TimeLimit`` (truncation); ``None`` means the environment ends its
    episodes by itself.
    """

    id: str
    entry_point: str
    max_episode_steps: int | None = None
    kwargs: dict[str, Any] = field(default_factory=dict)


ENV_ENTRIES: tuple[EnvEntry, ...] = (
    EnvEntry("geql/Blackjack-v0", "geql.envs.blackjack:BlackjackEnv"),
    EnvEntry("geql/NChain-v0", "geql.envs.chain:NChainEnv", max_episode_steps=1000),
    EnvEntry(
        "geql/VisualGridWorld-v0", "geql.envs.visual_grid:VisualGridWorldEnv", max_episode_steps=80
    ),
    EnvEntry(
        "geql/VisualHillClimbing-v0",
        "geql.envs.hill_climb:VisualHillClimbingEnv",
        max_episode_steps=80,
    ),
)

ENV_IDS: tuple[str, ...] = tuple(entry.id for entry in ENV_ENTRIES)


def register_envs() -> list[str]:
    """Register every entry of ``ENV_ENTRIES`` not yet in the Gymnasium registry.

    Returns the ids registered by this call (empty when all were already there).
    """
    added = []
    for entry in ENV_ENTRIES:
        if entry.id in gym.registry:
            continue
        gym.register(
            id=entry.id,
            entry_point=entry.entry_point,
            max_episode_steps=entry.max_episode_steps,
            kwargs=dict(entry.kwargs),
        )
        added.append(entry.id)
    return added


def register_on_demand(env_id: str) -> None:
    """Register ``env_id`` now if it is one geql registers only when asked for.

    MinAtar's ``MinAtar/<Game>-v0`` and ``-v1`` (:mod:`geql.envs.minatar`): registering them
    needs no import of the optional package, and an id geql does not know is left to Gymnasium.
    Call it wherever an env id from the user or a file is looked up in ``gymnasium.registry``.

    Raises
    ------
    EnvironmentMismatchError
        The id needs an optional package that is not installed (one line naming the extra).
    """
    register_minatar(env_id)
