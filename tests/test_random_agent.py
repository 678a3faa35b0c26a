"""The ``random`` agent: the uniform random policy behind the agent interface, so specs and
benchmarks put random play beside the learners (history, budgets, predict, save/load, CLI)."""

from __future__ import annotations

import numpy as np
import pytest

import geql
from geql import registry
from geql.agents.random_agent import RandomAgent
from geql.cli import main
from geql.errors import ConfigError


def test_it_is_a_registered_standalone_agent_with_no_parameters() -> None:
    assert "random" in registry.methods() and registry.standalone_agent("random") is not None
    agent = geql.make_agent("CartPole-v1", "random", seed=0)
    assert isinstance(agent, RandomAgent) and agent.config["exploration"] is None
    with pytest.raises(ConfigError, match=r"unknown hyperparameter\(s\) \['max_depth'\]"):
        geql.make_agent("CartPole-v1", "random", seed=0, max_depth=3)


def test_learning_plays_episodes_recorded_as_any_agents() -> None:
    agent = geql.make_agent("CartPole-v1", "random", seed=1)
    returns = agent.learn(20)
    history = agent.history_
    assert len(history) == 20 and agent.episodes_done_ == 20
    np.testing.assert_array_equal(returns, history.returns)
    assert history.returns == [float(n) for n in history.lengths]  # CartPole: 1 per step
    assert all(t > 0 for t in history.wall_times) and all(t >= 0 for t in history.cpu_times)
    # CartPole's random play: about 22 steps an episode, far from a learner's 500.
    assert 10 < np.mean(history.lengths) < 40
    # The same seed plays the same episodes; another seed others.
    np.testing.assert_array_equal(
        geql.make_agent("CartPole-v1", "random", seed=1).learn(20), returns
    )
    assert not np.array_equal(geql.make_agent("CartPole-v1", "random", seed=2).learn(20), returns)


def test_a_step_budget_ends_with_the_episode_that_reaches_it() -> None:
    agent = geql.make_agent("CartPole-v1", "random", seed=3)
    agent.learn(total_timesteps=500)
    steps = sum(agent.history_.lengths)
    assert steps >= 500 and steps - agent.history_.lengths[-1] < 500


@pytest.mark.parametrize("deterministic", [True, False])
def test_predict_is_uniform_over_the_actions(deterministic: bool) -> None:
    """``deterministic=True`` too: every action's value is 0, and ties are broken at random."""
    env_id = "geql/NChain-v0"
    agent = geql.make_agent(env_id, "random", seed=4)
    obs, _ = agent.env.reset(seed=0)
    np.testing.assert_array_equal(agent.action_values(obs), np.zeros(agent.env.action_space.n))
    draws = [agent.predict(obs, deterministic=deterministic)[0] for _ in range(2000)]
    assert all(type(a) is int for a in draws)
    counts = np.bincount(draws, minlength=2)
    assert counts.size == 2 and abs(counts[0] - 1000) < 150  # 5 standard deviations


def test_a_saved_random_agent_loads_and_acts_as_its_original(tmp_path) -> None:
    agent = geql.make_agent("CartPole-v1", "random", seed=5)
    agent.learn(4)
    agent.save(tmp_path / "random.npz")
    loaded = geql.load(tmp_path / "random.npz")
    assert isinstance(loaded, RandomAgent) and loaded.episodes_done_ == 4
    obs, _ = loaded.env.reset(seed=0)
    assert [loaded.predict(obs)[0] for _ in range(50)] == [agent.predict(obs)[0] for _ in range(50)]
    assert loaded.learn(2).shape == (2,)


def test_geql_train_runs_it(tmp_path, capsys) -> None:
    code = main(["train", "CartPole-v1", "-a", "random", "-n", "5", "--eval", "3",
                 "--save", str(tmp_path / "random.npz")])  # fmt: skip
    assert code in (0, None)
    assert "random" in capsys.readouterr().out
    assert geql.load(tmp_path / "random.npz").episodes_done_ == 5
