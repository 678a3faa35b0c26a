"""geql's environments, registered with Gymnasium as ``geql/<Name>-v0`` on import."""

from geql.envs.registration import ENV_IDS, register_envs

register_envs()

# Short names the CLI accepts for the registered ids.
SHORT_NAMES = {
    "blackjack": "geql/Blackjack-v0",
    "nchain": "geql/NChain-v0",
    "visual-grid": "geql/VisualGridWorld-v0",
    "hill-climbing": "geql/VisualHillClimbing-v0",
}

__all__ = ["ENV_IDS", "SHORT_NAMES", "register_envs"]
