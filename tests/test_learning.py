"""Statistical learning tests with fixed seeds: the paper's claims that must hold at small scale.

Each comparison uses enough seeds that the margin is several standard errors, and fixed seeds so
the outcome is the same on every run.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import geql
from geql.envs.blackjack import policy_value
from geql.evaluation import evaluate_greedy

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


@pytest.mark.slow
def test_blackjack_default_booster_beats_linear_and_always_stick() -> None:
    """geql's default preset, no hyperparameters passed."""
    seeds = range(20)
    booster, agents = _mean_returns("geql/Blackjack-v0", "booster", "uniform", seeds, 500)
    linear, _ = _mean_returns("geql/Blackjack-v0", "linear", "uniform", seeds, 500)
    test = stats.ttest_ind(booster, linear, equal_var=False)
    assert booster.mean() > linear.mean()
    assert test.pvalue < 0.05, (booster.mean(), linear.mean(), test.pvalue)
    greedy = np.array([policy_value(agent.greedy_action) for agent in agents])  # exact values
    # Measured -0.0928 +- 0.0029 (optimum -0.0431); always sticking is -0.1829.
    assert greedy.mean() >= ALWAYS_STICK + 0.05, greedy.mean()


@pytest.mark.slow
def test_blackjack_paper_preset_booster_stays_at_always_stick() -> None:
    """A finding, kept honest: Algorithm 1 as written cannot learn from one-row trees."""
    seeds = range(5)
    _, agents = _mean_returns("geql/Blackjack-v0", "booster", "uniform", seeds, 500, preset="paper")
    greedy = np.array([policy_value(agent.greedy_action) for agent in agents])
    assert greedy.mean() < ALWAYS_STICK + 0.02, greedy


@pytest.mark.slow
def test_cartpole_default_booster_learns() -> None:
    """geql's default preset on the first env a user tries: far above random (about 22)."""
    seeds = range(3)
    last_100 = []
    for seed in seeds:
        agent = geql.make_agent(gym.make("CartPole-v1"), seed=seed)
        last_100.append(agent.learn(300)[-100:].mean())
    # The target: a mean of at least 195 over the last 100 of 300 episodes. Measured
    # 261 / 308 / 241 on these seeds, 289 over seeds 0-9 and 40-49 (geql-v3, a round per 50
    # steps: 311, and geql-v2 311; benchmarks/ablation_defaults.py); geql-v1 got 165 over seeds
    # 0-19, the paper preset 10.
    assert np.mean(last_100) >= 195 and min(last_100) > 150, last_100
    greedy = evaluate_greedy(agent, gym.make("CartPole-v1"), 5, seed=99)
    assert greedy.mean() > 150, greedy


@pytest.mark.slow
def test_long_horizon_preset_swings_acrobot_up() -> None:
    """Acrobot's reward comes about 100 steps after the decisions that earn it: the long-horizon
    preset's greedy policy after 30,000 env steps (as benchmarks/compare_sb3.py evaluates it)."""
    greedy = []
    for seed in range(3):
        env = gym.make("Acrobot-v1")
        agent = geql.make_agent(env, "booster", "uniform", seed=seed, preset="geql-long-horizon")
        agent.learn(total_timesteps=30_000)
        greedy.append(evaluate_greedy(agent, env, 20, seed=1000 + seed).mean())
    # Measured -85.7 / -100.3 / -91.0 (-90.5 +- 1.5 over seeds 0-9; SB3 DQN -86.5 +- 4.0); the
    # default preset -104.2 / -106.6 / -100.4 (-106.1 +- 1.4), a random policy -500.
    assert np.mean(greedy) > -100 and min(greedy) > -115, greedy


@pytest.mark.slow
def test_long_run_preset_keeps_its_cartpole_policy() -> None:
    """Under the defaults CartPole's greedy policy peaks after about 50 target refreshes and falls
    as more accumulate; the long-run preset's final policy (no policy selection: the model the
    run ends with) holds at 60,000 env steps."""
    greedy = []
    for seed in range(3):
        env = gym.make("CartPole-v1")
        agent = geql.make_agent(
            env, "booster", "uniform", seed=seed, preset="geql-long-run", selection_steps=0
        )
        agent.learn(total_timesteps=60_000)
        greedy.append(evaluate_greedy(agent, env, 20, seed=1000 + seed).mean())
    # Measured 491.4 / 483.4 / 452.2; the defaults' final policies, trained as long on the same
    # seeds, 316.7 / 142.5 / 190.2 (the README's long-run tables: 30 seeds, with selection too).
    assert np.mean(greedy) > 400 and min(greedy) > 300, greedy


@pytest.mark.slow
def test_nchain_rmax_beats_iauu_beats_uniform() -> None:
    seeds = range(200)
    chain = {"env_kwargs": {"max_episode_steps": 100}}
    rmax, _ = _mean_returns("geql/NChain-v0", "rmax", None, seeds, 50, **chain)
    iauu, _ = _mean_returns("geql/NChain-v0", "tabular", "iauu", seeds, 50, **chain)
    uniform, _ = _mean_returns("geql/NChain-v0", "tabular", "uniform", seeds, 50, **chain)
    assert rmax.mean() > iauu.mean() > uniform.mean()
    assert stats.ttest_ind(rmax, iauu, equal_var=False).pvalue < 0.01
    assert stats.ttest_ind(iauu, uniform, equal_var=False).pvalue < 0.01


def test_nchain_rmax_beats_uniform_at_small_scale() -> None:
    """The fast lane's share of the claim above: RMax's lead over uniform exploration is wide
    enough to show on a few seeds and short episodes."""
    seeds = range(20)
    chain = {"env_kwargs": {"max_episode_steps": 50}}
    rmax, _ = _mean_returns("geql/NChain-v0", "rmax", None, seeds, 20, **chain)
    uniform, _ = _mean_returns("geql/NChain-v0", "tabular", "uniform", seeds, 20, **chain)
    assert rmax.mean() > uniform.mean()
    assert stats.ttest_ind(rmax, uniform, equal_var=False).pvalue < 0.01


@pytest.mark.slow
def test_tabular_keeps_learning_in_long_runs_under_geql_defaults() -> None:
    """The paper's alpha_t = 0.15 / (1 + 0.04 t) is 0.002 by episode 2000 and learning stalls;
    geql's constant step keeps improving. Measured (10 seeds, mean return per 50-step episode,
    episodes 1000-1500 -> 2500-3000): paper 599 -> 609, geql 718 -> 985. Per seed the outcome is
    bimodal (the far reward found or not), so the test compares the improvements, not the ends."""
    gains = {}
    for preset in ("paper", "geql"):
        middle, last = [], []
        for seed in range(10):
            env = gym.make("geql/NChain-v0", max_episode_steps=50)
            agent = geql.make_agent(env, "tabular", "uniform", seed=seed, preset=preset)
            returns = agent.learn(3000)
            middle.append(returns[1000:1500].mean())
            last.append(returns[2500:].mean())
        gains[preset] = np.mean(last) - np.mean(middle)
    assert agent.q_function.alpha(2000) == 0.1
    assert gains["geql"] > 100 and gains["geql"] > gains["paper"] + 100, gains
