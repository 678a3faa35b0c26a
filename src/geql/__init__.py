"""geql: exploratory gradient boosting for reinforcement learning (GEQL and IAUU).

Examples
--------
>>> import gymnasium as gym, geql
>>> env = gym.make("geql/Blackjack-v0")
>>> agent = geql.make_agent(env, "booster", exploration="iauu", seed=0)
>>> returns = agent.learn(episodes=500)
"""

import importlib

# The one place the version is written: pyproject.toml reads it (setuptools' dynamic version,
# found without importing geql).
__version__ = "0.2.0"

from geql._numba_cache import ensure_cache_dir  # noqa: E402

ensure_cache_dir()  # before anything imports numba: a read-only install must still start

from geql import api  # noqa: E402  (geql.DEFAULTS reads it)
from geql import envs as envs  # noqa: E402  (registers the geql/ environment ids with Gymnasium)
from geql.agents.base import Agent  # noqa: E402
from geql.agents.history import EpisodeHistory, EpisodeRecord  # noqa: E402
from geql.api import APPROXIMATORS, EXPLORATIONS, load, load_params, make_agent  # noqa: E402
from geql.callbacks import EvalCallback  # noqa: E402
from geql.envs import ENV_IDS  # noqa: E402
from geql.evaluation import evaluate_greedy, greedy_rollouts  # noqa: E402
from geql.registry import register  # noqa: E402

__all__ = [
    "APPROXIMATORS",
    "DEFAULTS",
    "ENV_IDS",
    "EXPLORATIONS",
    "Agent",
    "EpisodeHistory",
    "EpisodeRecord",
    "EvalCallback",
    "__version__",
    "evaluate_greedy",
    "greedy_rollouts",
    "load",
    "load_params",
    "make_agent",
    "tune",
    "register",
]


def __getattr__(name: str) -> object:
    """``geql.DEFAULTS``, computed when read (see :mod:`geql.api`): ``import geql`` stays light.

    ``geql.tune`` is :func:`geql.tuning.tune`, looked up by name when first read, as the
    registry's entry points are: the tuning layer sits above this facade (it drives the
    experiment backends) and needs Optuna, which ``import geql`` must not.
    """
    if name == "DEFAULTS":
        return api.DEFAULTS
    if name == "tune":
        return importlib.import_module("geql.tuning").tune
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
