"""geql's environments, registered with Gymnasium as ``geql/<Name>-v0`` on import.

MinAtar's ids (``MinAtar/<Game>-v0``) are registered when first asked for
(:func:`register_on_demand`), if the optional ``minatar`` package is installed.
"""

from geql.envs.minatar import MINATAR_IDS
from geql.envs.registration import ENV_IDS, register_envs, register_on_demand

register_envs()

# Short names the CLI accepts for the registered ids.
SHORT_NAMES = {
    "blackjack": "geql/Blackjack-v0",
    "nchain": "geql/NChain-v0",
    "visual-grid": "geql/VisualGridWorld-v0",
    "hill-climbing": "geql/VisualHillClimbing-v0",
}

__all__ = ["ENV_IDS", "MINATAR_IDS", "SHORT_NAMES", "register_envs", "register_on_demand"]
