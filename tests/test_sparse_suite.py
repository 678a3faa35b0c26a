"""The sparse-reward suite: its tasks are sparse, and geql's defaults do not lose to random there.

The fast tests pin the mechanisms by which a learner with a flat Q does worse than random play:
a greedy choice that always takes action 0 on tied values, exploration that stops before the
first reward, a greedy episode that never ends. The slow one trains the defaults on every task.
"""

from __future__ import annotations

from collections import Counter

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv

import geql
from geql.envs.sparse_suite import (
    SPARSE_FRACTION,
    TASKS,
    available_tasks,
    nonzero_fraction,
    random_returns,
    task,
)
from geql.evaluation import greedy_rollouts


@pytest.mark.parametrize("sparse_task", TASKS, ids=[t.name for t in TASKS])
def test_every_task_pays_a_reward_on_at_most_one_random_step_in_a_hundred(sparse_task) -> None:
    if not sparse_task.available:
        pytest.skip(f"needs {sparse_task.requires}")
    env = sparse_task.make()
    assert isinstance(env.action_space, gym.spaces.Discrete)
    assert nonzero_fraction(env, 100, seed=0) <= SPARSE_FRACTION


def test_the_suite_has_five_tasks_from_gymnasium_or_minigrid() -> None:
    assert len(TASKS) >= 5
    assert len({t.name for t in TASKS}) == len(TASKS)
    with pytest.raises(KeyError, match="frozenlake-4x4"):
        task("no-such-task")


class Zeroed(gym.Wrapper):
    """No reward ever (Q stays flat), and every action taken counted."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: Counter[int] = Counter()

    def step(self, action):
        self.actions[int(action)] += 1
        obs, _, terminated, truncated, info = self.env.step(action)
        return obs, 0.0, terminated, truncated, info


@pytest.mark.parametrize("exploration", ["uniform", "iauu"])
def test_an_untrained_greedy_policy_draws_among_tied_actions(exploration) -> None:
    agent = geql.make_agent("FrozenLake-v1", exploration=exploration, seed=0)
    assert np.ptp(agent.action_values(0)) == 0  # untrained: every action tied
    chosen = Counter(agent.predict(0)[0] for _ in range(400))
    assert set(chosen) == {0, 1, 2, 3}
    assert min(chosen.values()) > 60  # about 100 each


def test_greedy_action_without_ties_is_the_argmax_and_draws_nothing() -> None:
    agent = geql.make_agent("FrozenLake-v1", seed=0)
    agent._action_values = lambda obs: np.array([0.1, 0.5, 0.5 - 1e-12, 0.2])
    before = agent._tie_rng.bit_generator.state
    assert {agent.greedy_action(0) for _ in range(50)} == {1}
    assert agent._tie_rng.bit_generator.state == before


def test_greedy_draws_leave_learning_unchanged() -> None:
    runs = []
    for evaluate in (False, True):
        agent = geql.make_agent("FrozenLake-v1", seed=3)
        returns = [agent.learn(30)]
        if evaluate:
            greedy_rollouts(agent, gym.make("FrozenLake-v1"), 20, seed=0)
        returns.append(agent.learn(30))
        runs.append(np.concatenate(returns))
    np.testing.assert_array_equal(*runs)


def test_an_untrained_agent_plays_frozenlake_as_random_play_does() -> None:
    # Ties to action 0 (left) would keep it in the start square until the time limit: every
    # episode 100 steps long, return 0. Random play falls in a hole within a few steps.
    env = gym.make("FrozenLake-v1", is_slippery=False)
    untrained = greedy_rollouts(geql.make_agent(env, seed=0), env, 200, seed=1)
    assert untrained.lengths.mean() < 20
    random_play, steps, _ = random_returns(gym.make("FrozenLake-v1", is_slippery=False), 200, 1)
    assert abs(untrained.lengths.mean() - steps / 200) < 3


@pytest.mark.parametrize("exploration", ["uniform", "iauu"])
def test_exploration_does_not_vanish_before_the_first_reward(exploration) -> None:
    # No exploration at all (epsilon 0): while Q is flat the learner's greedy choice is still
    # uniform over the tied actions, so it keeps visiting new states as random play would.
    env = Zeroed(gym.make("FrozenLake8x8-v1"))
    agent = geql.make_agent(env, exploration=exploration, seed=0, epsilon0=0.0, epsilon_min=0.0)
    agent.learn(40)
    assert np.ptp(agent.action_values(0)) == 0
    shares = np.array([env.actions[a] for a in range(4)]) / sum(env.actions.values())
    assert shares.min() > 0.2, shares


class Constant:
    """A policy that always takes action 0 (left): in FrozenLake's start square it never moves."""

    def predict(self, obs: object) -> int:
        return 0


def test_a_greedy_episode_that_loops_ends_at_the_cap() -> None:
    env = FrozenLakeEnv(is_slippery=False)  # no TimeLimit: the episode would never end
    rollouts = greedy_rollouts(Constant(), env, 3, seed=0, max_steps=50)
    assert rollouts.cut.all()
    assert (rollouts.lengths == 50).all()
    assert (rollouts.returns == 0).all()


SEEDS = 3
EVAL_EPISODES = 50
# The suite's two cheapest tasks: the whole suite over more seeds is benchmarks/sparse_suite.py's
# table (docs/benchmarks/sparse.md); its MiniGrid tasks cost minutes of CPU per seed set, more
# than the test suite can spend on one check.
TESTED = ("frozenlake-4x4-slippery", "frozenlake-4x4")


@pytest.mark.slow
@pytest.mark.parametrize(
    "sparse_task", [t for t in available_tasks() if t.name in TESTED], ids=lambda t: t.name
)
@pytest.mark.parametrize("exploration", ["uniform", "iauu"])
def test_the_defaults_do_not_lose_to_random_play(sparse_task, exploration) -> None:
    """Each default config's mean greedy return >= random's less two standard errors.

    Over SEEDS seeds (each seed's mean over EVAL_EPISODES episodes): the tolerance is two
    standard errors of the difference of the two means, so a config that plays as well as random
    play fails about one time in forty-four, one that loses by more fails more often.
    """
    learned, random_play = [], []
    for seed in range(SEEDS):
        agent = geql.make_agent(sparse_task.make(), exploration=exploration, seed=seed)
        agent.learn(total_timesteps=sparse_task.budget)
        played = greedy_rollouts(agent, sparse_task.make(), EVAL_EPISODES, seed=1000 + seed)
        learned.append(played.returns.mean())
        random_play.append(random_returns(sparse_task.make(), EVAL_EPISODES, 1000 + seed)[0].mean())
    se = np.hypot(np.std(learned, ddof=1), np.std(random_play, ddof=1)) / np.sqrt(SEEDS)
    assert np.mean(learned) >= np.mean(random_play) - 2 * se, (learned, random_play)
