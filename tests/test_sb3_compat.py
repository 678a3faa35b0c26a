"""SB3's env checker passes on every geql env (skipped without the `compare` extra)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest

import geql.envs  # noqa: F401  (registers the env ids)

env_checker = pytest.importorskip(
    "stable_baselines3.common.env_checker", reason="needs pip install -e '.[compare]'"
)


@pytest.mark.parametrize(
    "env_id",
    [
        "geql/Blackjack-v0",
        "geql/NChain-v0",
        "geql/VisualGridWorld-v0",
        "geql/VisualHillClimbing-v0",
    ],
)
def test_sb3_check_env_passes(env_id: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env_checker.check_env(env.unwrapped, warn=True)
    messages = [str(w.message) for w in caught]
    if env_id == "geql/Blackjack-v0":
        # Gymnasium's Blackjack observation is a Tuple, which SB3 policies do not take (ours
        # follows Gymnasium's); the checker says so and finds nothing else.
        assert len(messages) == 1 and "Tuple" in messages[0]
    else:
        assert messages == []
    env.close()
