"""Library helpers for running policies: greedy evaluation and random rollouts.

The model is Stable-Baselines3's ``common/evaluation.py``: helpers that tests, benchmarks, the
CLI and the agents' builders share live here, never in a CLI module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from geql.config import is_count
from geql.errors import ConfigError, EnvironmentMismatchError

# Where a greedy episode is cut in an env without a time limit (a policy that loops forever).
MAX_EVAL_STEPS = 100_000


@dataclass(frozen=True)
class GreedyRollouts:
    """What :func:`greedy_rollouts` played: each episode's return and length, and which were cut."""

    returns: np.ndarray
    lengths: np.ndarray
    cut: np.ndarray  # bool: the episode had not ended after max_steps steps


def _env_name(env: gym.Env) -> str:
    spec = getattr(env, "spec", None)
    return getattr(spec, "id", None) or type(env.unwrapped).__name__


def check_rollout(
    agent: Any, env: gym.Env, episodes: Any, seed: Any, max_steps: Any, where: str
) -> None:
    """A one-line geql error for rollouts that cannot run, before any episode.

    A ConfigError for a count that is not a non-negative int (``max_steps``: a positive one) or
    a seed that is not one; an EnvironmentMismatchError for an agent that learned on an env
    with other spaces than ``env`` (an agent without an ``env``, a bare policy, is not checked).
    """
    if not isinstance(env, gym.Env):
        raise EnvironmentMismatchError(f"{where}: env must be a gymnasium.Env, got {env!r}")
    for name, value in (("episodes", episodes), ("seed", seed)):
        if not is_count(value):
            raise ConfigError(f"{where}: {name} must be a non-negative int, got {value!r}")
    if not is_count(max_steps) or max_steps == 0:
        raise ConfigError(f"{where}: max_steps must be a positive int, got {max_steps!r}")
    learned_on = getattr(agent, "env", None)
    if not isinstance(learned_on, gym.Env):
        return
    for key in ("observation_space", "action_space"):
        theirs, ours = getattr(learned_on, key), getattr(env, key)
        if theirs != ours:
            name = key.replace("_", " ")
            theirs_text, ours_text = (" ".join(str(s).split()) for s in (theirs, ours))  # 1 line
            raise EnvironmentMismatchError(
                f"{where}: the agent learned on {_env_name(learned_on)}, whose {name} is "
                f"{theirs_text}; this env ({_env_name(env)}) has {ours_text}"
            )


def greedy_rollouts(
    agent: Any, env: gym.Env, episodes: int, seed: int, max_steps: int = MAX_EVAL_STEPS
) -> GreedyRollouts:
    """``agent``'s greedy policy (``agent.greedy_action``) over ``episodes`` fresh episodes.

    An episode that has not ended after ``max_steps`` steps (a greedy policy that loops forever
    in an env without a time limit, such as CliffWalking) is cut there: its return so far.
    Bad arguments and an agent that learned on an env with other spaces are refused before any
    episode (:func:`check_rollout`).
    """
    check_rollout(agent, env, episodes, seed, max_steps, "greedy_rollouts")
    returns = np.empty(episodes)
    lengths = np.empty(episodes, dtype=np.int64)
    cut = np.zeros(episodes, dtype=bool)
    # The env's own observations, its spaces checked above: no per-step check. A bare policy
    # object without greedy_action (benchmarks/gbrl_ppo.py's) has a predict returning the int.
    act = getattr(agent, "greedy_action", None) or agent.predict
    obs, _ = env.reset(seed=seed)
    for i in range(episodes):
        total, done, steps = 0.0, False, 0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += float(reward)
            steps += 1
            ended = terminated or truncated
            cut[i] = not ended and steps >= max_steps
            done = ended or cut[i]
        returns[i], lengths[i] = total, steps
        obs, _ = env.reset()
    return GreedyRollouts(returns, lengths, cut)


def evaluate_greedy(
    agent: Any, env: gym.Env, episodes: int, seed: int, max_steps: int = MAX_EVAL_STEPS
) -> np.ndarray:
    """Returns of ``agent``'s greedy policy over ``episodes`` fresh episodes.

    An episode that has not ended after ``max_steps`` steps is cut there (see
    :func:`greedy_rollouts`, which also says which were). Bad arguments and an agent that
    learned on an env with other spaces are refused before any episode (:func:`check_rollout`).
    """
    check_rollout(agent, env, episodes, seed, max_steps, "evaluate_greedy")
    return greedy_rollouts(agent, env, episodes, seed, max_steps).returns


def random_states(
    env: gym.Env,
    featurize: Callable[[Any], np.ndarray],
    n_samples: int,
    seed_seq: np.random.SeedSequence,
) -> np.ndarray:
    """Feature vectors of ``n_samples`` states visited by a uniformly random policy."""
    rng = np.random.default_rng(seed_seq)
    n_actions = int(env.action_space.n)
    states = []
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    while len(states) < n_samples:
        states.append(featurize(obs))
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(n_actions)))
        if terminated or truncated:
            obs, _ = env.reset()
    return np.asarray(states)
