"""geql: exploratory gradient boosting for reinforcement learning (GEQL and IAUU).

>>> import gymnasium as gym, geql
>>> env = gym.make("geql/Blackjack-v0")
>>> agent = geql.make_agent(env, "booster", exploration="iauu", seed=0)
>>> returns = agent.learn(episodes=500)
"""

from geql import envs as envs  # registers the geql/ environment ids with Gymnasium
from geql.agents.base import Agent
from geql.agents.history import EpisodeHistory, EpisodeRecord
from geql.api import APPROXIMATORS, DEFAULTS, EXPLORATIONS, load, make_agent
from geql.envs import ENV_IDS
from geql.evaluation import evaluate_greedy
from geql.registry import register

__version__ = "0.1.0"

__all__ = [
    "APPROXIMATORS",
    "DEFAULTS",
    "ENV_IDS",
    "EXPLORATIONS",
    "Agent",
    "EpisodeHistory",
    "EpisodeRecord",
    "__version__",
    "evaluate_greedy",
    "load",
    "make_agent",
    "register",
]
