"""Statistical learning tests with fixed seeds: the paper's claims that must hold at small scale.

Each comparison uses enough seeds that the margin is several standard errors, and fixed seeds so
the outcome is the same on every run.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from scipy import stats

import geql
from geql.agents.cli import evaluate_greedy

ALWAYS_STICK = -0.18292  # exact expected return of always sticking (S&B rules, infinite deck)


def _mean_returns(
    env_id: str,
    approximator: str,
    exploration: str | None,
    seeds: range,
    episodes: int,
    env_kwargs: dict | None = None,
    **settings,
) -> tuple:
    means, agents = [], []
    for seed in seeds:
        env = gym.make(env_id, **(env_kwargs or {}))
        agent = geql.make_agent(env, approximator, exploration, seed=seed, **settings)
        means.append(agent.learn(episodes).mean())
        agents.append(agent)
    return np.array(means), agents


def test_blackjack_booster_beats_linear_and_always_stick() -> None:
    seeds = range(20)
    booster, agents = _mean_returns("geql/Blackjack-v0", "booster", "uniform", seeds, 500, window=5)
    linear, _ = _mean_returns("geql/Blackjack-v0", "linear", "uniform", seeds, 500)
    test = stats.ttest_ind(booster, linear, equal_var=False)
    assert booster.mean() > linear.mean()
    assert test.pvalue < 0.05, (booster.mean(), linear.mean(), test.pvalue)
    greedy = [
        evaluate_greedy(agent, gym.make("geql/Blackjack-v0"), 2000, seed=1000 + i).mean()
        for i, agent in enumerate(agents)
    ]
    # 40,000 hands: a standard error near 0.005, far below the measured margin (about 0.08).
    assert np.mean(greedy) >= ALWAYS_STICK


def test_nchain_rmax_beats_iauu_beats_uniform() -> None:
    seeds = range(200)
    chain = {"env_kwargs": {"max_episode_steps": 100}}
    rmax, _ = _mean_returns("geql/NChain-v0", "rmax", None, seeds, 50, **chain)
    iauu, _ = _mean_returns("geql/NChain-v0", "tabular", "iauu", seeds, 50, **chain)
    uniform, _ = _mean_returns("geql/NChain-v0", "tabular", "uniform", seeds, 50, **chain)
    assert rmax.mean() > iauu.mean() > uniform.mean()
    assert stats.ttest_ind(rmax, iauu, equal_var=False).pvalue < 0.01
    assert stats.ttest_ind(iauu, uniform, equal_var=False).pvalue < 0.01
