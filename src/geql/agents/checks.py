"""Checks of what an agent is handed: ``learn``'s budget and callback, a seed, the env's values.

Each failure is one line naming the argument, or the env and the step where a value went bad.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from geql.config import is_count
from geql.errors import ConfigError


def check_budget(episodes: Any, total_timesteps: Any) -> tuple[int | None, int | None]:
    """``learn``'s budget, checked: exactly one of a number of episodes or of env steps."""
    if episodes is None and total_timesteps is None:
        raise ConfigError("learn() needs a budget: give episodes or total_timesteps (env steps)")
    if episodes is not None and total_timesteps is not None:
        raise ConfigError("give learn() either episodes or total_timesteps (env steps), not both")
    for name, value in (("episodes", episodes), ("total_timesteps", total_timesteps)):
        if value is not None and not is_count(value):
            raise ConfigError(f"learn(): {name} must be a non-negative int, got {value!r}")
    return (
        None if episodes is None else int(episodes),
        None if total_timesteps is None else int(total_timesteps),
    )


def check_callback(callback: Any) -> None:
    """A ConfigError unless ``callback`` is ``None`` or callable (see :data:`Callback`)."""
    if callback is not None and not callable(callback):
        raise ConfigError(
            f"learn(): callback must be None or a callable taking each EpisodeRecord, "
            f"got {callback!r}"
        )


def check_seed(seed: Any, where: str) -> np.random.SeedSequence:
    """``seed`` as a SeedSequence, or a ConfigError naming it.

    ``None`` (fresh entropy), a non-negative int (numpy's too) or a SeedSequence; numpy's own
    errors for the rest (a negative int, a float, a string) would not name the argument.
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is not None and not is_count(seed):
        raise ConfigError(
            f"{where}: seed must be a non-negative int or a numpy SeedSequence, got {seed!r}"
        )
    return np.random.SeedSequence(seed)


def non_finite_message(env: gym.Env, what: str, value: Any, episode: int, step: int) -> str:
    """The one line saying where ``env`` first gave a non-finite reward or observation."""
    spec = getattr(env, "spec", None)
    name = getattr(spec, "id", None) or type(env.unwrapped).__name__
    shown = " ".join(repr(value if what == "reward" else np.asarray(value).tolist()).split())
    shown = shown if len(shown) <= 80 else shown[:77] + "..."
    thing = "reward" if what == "reward" else "observation (features)"
    return (
        f"env {name} returned a non-finite {thing} {shown} at episode {episode}, step {step} "
        "(step 0: the reset); geql learns from finite values only"
    )
