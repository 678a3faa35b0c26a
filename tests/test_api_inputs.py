"""Every bad input to the Python API is one clear line: a geql error naming the argument and value.

Issue 33's part for ``make_agent``, ``learn``, ``predict``, ``evaluate_greedy`` and the
hyperparameters' validation; and an env that emits NaN or infinity while an agent learns.
"""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import geql
from geql.errors import ConfigError, EnvironmentMismatchError


def _one_line(caught: pytest.ExceptionInfo) -> str:
    message = str(caught.value)
    assert "\n" not in message
    return message


# -- hyperparameters: numpy scalars are numbers, floats are not integers --------------------------
def test_numpy_scalars_are_accepted_as_hyperparameters_and_saved_as_python_numbers(
    tmp_path,
) -> None:
    agent = geql.make_agent(
        "geql/NChain-v0", "booster", gamma=np.float32(0.9), max_depth=np.int64(3), seed=0
    )
    assert type(agent.config["gamma"]) is float and type(agent.config["max_depth"]) is int
    assert agent.config["max_depth"] == 3
    assert agent.config["gamma"] == pytest.approx(0.9)
    agent.learn(episodes=1)
    agent.save(tmp_path / "agent.npz")  # the config is JSON: numpy scalars would not be
    assert geql.load(tmp_path / "agent.npz").config == agent.config


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("max_depth", 3.0, "max_depth must be an integer, got 3.0"),
        ("max_depth", np.float64(3.0), "max_depth must be an integer, got np.float64(3.0)"),
        ("max_depth", True, "max_depth must be an integer, got True"),
        ("gamma", True, "gamma must be a number, got True"),
        ("gamma", np.bool_(True), "gamma must be a number, got np.True_"),
        ("gamma", np.complex128(0.5), "gamma must be a number"),
    ],
)
def test_a_float_is_not_an_integer_and_a_bool_is_not_a_number(name, value, expected) -> None:
    with pytest.raises(ConfigError, match=f"^[^:]+: {re.escape(expected)}") as caught:
        geql.make_agent("geql/NChain-v0", "booster", **{name: value})
    _one_line(caught)


# -- learn: the budget and the callback ---------------------------------------------------------
@pytest.fixture(scope="module")
def frozen_lake_agent():
    return geql.make_agent("FrozenLake-v1", "tabular", "uniform", seed=0)


@pytest.mark.parametrize(
    ("budget", "expected"),
    [
        ({"episodes": -1}, "learn(): episodes must be a non-negative int, got -1"),
        ({"episodes": 1.5}, "learn(): episodes must be a non-negative int, got 1.5"),
        ({"episodes": math.nan}, "learn(): episodes must be a non-negative int, got nan"),
        ({"episodes": "3"}, "learn(): episodes must be a non-negative int, got '3'"),
        ({"episodes": True}, "learn(): episodes must be a non-negative int, got True"),
        ({"total_timesteps": -1}, "learn(): total_timesteps must be a non-negative int, got -1"),
        ({}, "learn() needs a budget: give episodes or total_timesteps (env steps)"),
        ({"episodes": 1, "total_timesteps": 1}, "give learn() either episodes or total_timesteps"),
        ({"episodes": 1, "callback": 42}, "learn(): callback must be None or a callable"),
    ],
)
def test_a_bad_budget_or_callback_is_one_config_error_before_any_episode(
    frozen_lake_agent, budget, expected
) -> None:
    with pytest.raises(ConfigError, match=re.escape(expected)) as caught:
        frozen_lake_agent.learn(**budget)
    _one_line(caught)
    assert frozen_lake_agent.episodes_done_ == 0


def test_numpy_integers_are_budgets_and_any_callable_is_a_callback() -> None:
    agent = geql.make_agent("FrozenLake-v1", "tabular", "uniform", seed=0)
    assert len(agent.learn(episodes=np.int64(3))) == 3
    agent.learn(total_timesteps=np.int32(5))
    seen = []
    agent.learn(episodes=2, callback=seen.append)
    assert len(seen) == 2


# -- make_agent: the seed -----------------------------------------------------------------------
@pytest.mark.parametrize("seed", [-1, 1.5, "abc", True, [1, 2]])
def test_a_bad_seed_is_one_config_error_before_the_env_is_made(seed, monkeypatch) -> None:
    def no_env(*args, **kwargs):
        raise AssertionError("the env was made before the seed was checked")

    monkeypatch.setattr(gym, "make", no_env)
    expected = f"make_agent: seed must be a non-negative int or a numpy SeedSequence, got {seed!r}"
    with pytest.raises(ConfigError, match=re.escape(expected)) as caught:
        geql.make_agent("FrozenLake-v1", "tabular", "uniform", seed=seed)
    _one_line(caught)


def test_a_numpy_integer_seed_is_the_same_seed_as_the_python_int() -> None:
    one = geql.make_agent("FrozenLake-v1", "tabular", "uniform", seed=np.int64(7))
    two = geql.make_agent("FrozenLake-v1", "tabular", "uniform", seed=7)
    assert one.config == two.config
    np.testing.assert_array_equal(one.learn(episodes=5), two.learn(episodes=5))
    np.testing.assert_array_equal(one.q_function.table_, two.q_function.table_)


# -- predict and action_values: the observation must fit the env's space ------------------------
@pytest.fixture(scope="module")
def cartpole_agent():
    return geql.make_agent("CartPole-v1", "linear", "uniform", seed=0)


@pytest.mark.parametrize(
    ("obs", "got"),
    [
        (-1, "expected an integer in [0, 16), got -1"),
        (16, "expected an integer in [0, 16), got 16"),
        (1.7, "expected an integer in [0, 16), got 1.7"),
        (math.nan, "expected an integer in [0, 16), got nan"),
        ("a", "expected an integer in [0, 16), got 'a'"),
        ({}, "expected an integer in [0, 16), got {}"),
        (np.array([3]), "expected an integer in [0, 16), got array([3])"),
    ],
)
def test_a_tabular_agent_refuses_a_state_outside_its_discrete_space(
    frozen_lake_agent, obs, got
) -> None:
    expected = (
        f"predict: the observation does not fit the env's observation space Discrete(16): {got}"
    )
    with pytest.raises(EnvironmentMismatchError, match=re.escape(expected)) as caught:
        frozen_lake_agent.predict(obs)
    _one_line(caught)
    with pytest.raises(EnvironmentMismatchError, match="^action_values: "):
        frozen_lake_agent.action_values(obs)


@pytest.mark.parametrize(
    ("obs", "got"),
    [
        (np.zeros(3), "expected shape (4,), got shape (3,)"),
        (np.zeros((2, 4)), "expected shape (4,), got shape (2, 4)"),
        (np.zeros((1, 4)), "expected shape (4,), got shape (1, 4)"),
        ("abcd", "expected numbers, got 'abcd' (dtype <U4)"),
        ({"x": 1}, "expected numbers, got {'x': 1} (dtype object)"),
        (object(), "expected numbers, got <object object at"),
        ([1, 2, [3]], "expected an array of shape (4,), got [1, 2, [3]]"),
        (np.zeros(4, complex), "expected numbers, got array([0.+0.j, 0.+0.j, 0.+0.j, 0.+0.j])"),
        (np.array([0.0, np.nan, 0.0, 0.0]), "expected finite values, got array([ 0., nan,"),
        (np.array([0.0, 0.0, -np.inf, 0.0]), "expected finite values, got array([ 0., 0., -inf,"),
    ],
)
def test_a_box_agent_refuses_an_observation_of_another_shape_kind_or_not_finite(
    cartpole_agent, obs, got
) -> None:
    with pytest.raises(EnvironmentMismatchError, match=re.escape(got)) as caught:
        cartpole_agent.predict(obs)
    message = _one_line(caught)
    assert message.startswith(
        "predict: the observation does not fit the env's observation space Box("
    )


def test_a_tuple_observation_is_checked_part_by_part() -> None:
    agent = geql.make_agent("geql/Blackjack-v0", "tabular", "uniform", seed=0)
    assert isinstance(agent.predict((12, 3, 0))[0], int)
    with pytest.raises(
        EnvironmentMismatchError, match=r"expected a tuple of 3 parts, got \(12, 3\)"
    ):
        agent.predict((12, 3))
    with pytest.raises(EnvironmentMismatchError, match=r"part 2: expected an integer in \[0, 2\)"):
        agent.predict((12, 3, 5))


def test_what_the_env_returns_and_its_array_likes_are_accepted(cartpole_agent) -> None:
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    action, recurrent = cartpole_agent.predict(obs)
    assert type(action) is int and recurrent is None
    for same in (obs.astype(np.float64), obs.tolist(), tuple(obs.tolist()), [0, 0, 0, 0]):
        assert type(cartpole_agent.predict(same)[0]) is int
    # A Box's bounds are not enforced: CartPole's cart position is declared within 4.8.
    assert type(cartpole_agent.predict(np.array([9.0, 0.0, 0.0, 0.0]))[0]) is int
    lake = geql.make_agent("FrozenLake-v1", "tabular", "uniform", seed=0)
    for state in (3, np.int64(3), np.array(3)):  # untrained, all tied: compare the values
        np.testing.assert_array_equal(lake.action_values(state), lake.action_values(3))
        assert type(lake.predict(state)[0]) is int


@pytest.mark.parametrize(
    ("env_id", "method", "bad"),
    [
        ("FrozenLake-v1", "tabular", -1),
        ("geql/NChain-v0", "rmax", -1),
        ("CartPole-v1", "linear", np.zeros(5)),
        ("CartPole-v1", "booster", np.full(4, np.nan)),
        ("CartPole-v1", "sb3-dqn", np.full(4, np.inf)),
    ],
)
def test_every_kind_of_agent_checks_the_observation_the_same_way(env_id, method, bad) -> None:
    if method.startswith("sb3"):
        pytest.importorskip("stable_baselines3")
    agent = geql.make_agent(env_id, method, "uniform", seed=0)
    with pytest.raises(EnvironmentMismatchError, match="^predict: the observation does not fit"):
        agent.predict(bad)
    with pytest.raises(EnvironmentMismatchError, match="^action_values: the observation does not"):
        agent.action_values(bad)


# -- evaluate_greedy: its counts, and an env the agent did not learn on --------------------------
class _NoEpisodes(gym.Wrapper):
    """An env whose reset fails the test: nothing may be played before the arguments are checked."""

    def reset(self, **kwargs):
        raise AssertionError("an episode began before the arguments were checked")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        ((-3, 0), "evaluate_greedy: episodes must be a non-negative int, got -3"),
        ((1.5, 0), "evaluate_greedy: episodes must be a non-negative int, got 1.5"),
        ((True, 0), "evaluate_greedy: episodes must be a non-negative int, got True"),
        ((2, -1), "evaluate_greedy: seed must be a non-negative int, got -1"),
        ((2, 0, 0), "evaluate_greedy: max_steps must be a positive int, got 0"),
    ],
)
def test_evaluate_greedy_refuses_bad_counts_before_any_episode(
    frozen_lake_agent, args, expected
) -> None:
    env = _NoEpisodes(gym.make("FrozenLake-v1"))
    with pytest.raises(ConfigError, match=re.escape(expected)) as caught:
        geql.evaluate_greedy(frozen_lake_agent, env, *args)
    _one_line(caught)


def test_evaluate_greedy_refuses_an_env_with_other_spaces_before_any_episode(
    frozen_lake_agent,
) -> None:
    expected = (
        "evaluate_greedy: the agent learned on FrozenLake-v1, whose observation space is "
        "Discrete(16); this env (CartPole-v1) has Box("
    )
    with pytest.raises(EnvironmentMismatchError, match=re.escape(expected)) as caught:
        geql.evaluate_greedy(frozen_lake_agent, _NoEpisodes(gym.make("CartPole-v1")), 2, 0)
    _one_line(caught)
    with pytest.raises(EnvironmentMismatchError, match="action space is Discrete.4.; this env"):
        geql.greedy_rollouts(frozen_lake_agent, _NoEpisodes(gym.make("geql/NChain-v0", n=16)), 2, 0)
    assert (
        len(geql.evaluate_greedy(frozen_lake_agent, gym.make("FrozenLake-v1"), np.int64(2), 0)) == 2
    )


# -- an env that emits NaN or infinity while an agent learns -------------------------------------
class NonFiniteEnv(gym.Env):
    """Two actions; at step ``at`` of episode ``episode`` (counting from 0) the ``what`` goes bad.

    ``what`` is ``"obs"`` (NaN in a Box observation), ``"reward"`` (NaN) or ``"inf-reward"``;
    ``discrete`` gives a ``Discrete(3)`` observation (for the tabular learners) instead of a Box.
    """

    def __init__(self, what="obs", at=3, episode=0, discrete=False) -> None:
        self.what, self.at, self.bad_episode, self.discrete = what, at, episode, discrete
        self.action_space = spaces.Discrete(2)
        self.observation_space = (
            spaces.Discrete(3) if discrete else spaces.Box(-10.0, 10.0, (2,), np.float64)
        )
        self.episode, self.steps = -1, 0

    def _obs(self, bad: bool):
        if self.discrete:
            return self.steps % 3
        return np.array([np.nan if bad else float(self.steps), 1.0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episode, self.steps = self.episode + 1, 0
        bad = self.episode == self.bad_episode and self.at == 0
        return self._obs(bad and self.what == "obs"), {}

    def step(self, action):
        self.steps += 1
        bad = self.episode == self.bad_episode and self.steps == self.at
        reward = 1.0
        if bad and self.what == "reward":
            reward = math.nan
        if bad and self.what == "inf-reward":
            reward = -math.inf
        return self._obs(bad and self.what == "obs"), reward, self.steps >= 6, False, {}


if "geqltest/NonFinite-v0" not in gym.registry:
    gym.register("geqltest/NonFinite-v0", entry_point=NonFiniteEnv, max_episode_steps=10)


@pytest.mark.parametrize(
    ("method", "what", "at", "episode", "expected"),
    [
        (
            "booster",
            "obs",
            3,
            1,
            "non-finite observation (features) [nan, 1.0] at episode 1, step 3",
        ),
        ("booster", "reward", 2, 0, "non-finite reward nan at episode 0, step 2"),
        ("booster", "inf-reward", 6, 2, "non-finite reward -inf at episode 2, step 6"),
        (
            "linear",
            "obs",
            0,
            1,
            "non-finite observation (features) [nan, 1.0] at episode 1, step 0",
        ),
        ("linear", "reward", 4, 1, "non-finite reward nan at episode 1, step 4"),
        ("batchboost", "reward", 1, 0, "non-finite reward nan at episode 0, step 1"),
        ("tabular", "reward", 2, 1, "non-finite reward nan at episode 1, step 2"),
        ("rmax", "inf-reward", 5, 0, "non-finite reward -inf at episode 0, step 5"),
    ],
)
def test_a_non_finite_observation_or_reward_stops_learning_naming_the_env_and_step(
    method, what, at, episode, expected
) -> None:
    discrete = method in ("tabular", "rmax")
    env = gym.make("geqltest/NonFinite-v0", what=what, at=at, episode=episode, discrete=discrete)
    options = {"rmax_rmax": 1.0} if method == "rmax" else {}
    agent = geql.make_agent(env, method, "uniform", seed=0, **options)
    with pytest.raises(EnvironmentMismatchError) as caught:
        agent.learn(episodes=4)
    message = _one_line(caught)
    assert message.startswith(
        f"env geqltest/NonFinite-v0 returned a {expected} (step 0: the reset)"
    )
    assert agent.episodes_done_ == episode  # the episodes before the bad one were learned


def test_an_env_without_a_registered_id_is_named_by_its_class() -> None:
    agent = geql.make_agent(NonFiniteEnv("reward", at=1), "linear", "uniform", seed=0)
    with pytest.raises(EnvironmentMismatchError, match="^env NonFiniteEnv returned a non-finite"):
        agent.learn(episodes=1)


@pytest.mark.parametrize(
    ("what", "expected"), [("obs", "observation (features)"), ("reward", "reward nan")]
)
def test_the_sb3_agents_stop_on_a_non_finite_value_the_same_way(what, expected) -> None:
    pytest.importorskip("stable_baselines3")
    env = gym.make("geqltest/NonFinite-v0", what=what, at=2, episode=1)
    agent = geql.make_agent(env, "sb3-dqn", seed=0, learning_starts=0, train_freq=4)
    with pytest.raises(EnvironmentMismatchError) as caught:
        agent.learn(episodes=3)
    message = _one_line(caught)
    assert message.startswith(f"env geqltest/NonFinite-v0 returned a non-finite {expected}")
    assert "at episode 1, step 2 (step 0: the reset)" in message


def test_greedy_evaluation_checks_the_env_once_not_every_observation(monkeypatch) -> None:
    """The env's own observations need no check per step: it cost as much as the action."""
    import gymnasium as gym

    import geql
    from geql.evaluation import evaluate_greedy

    agent = geql.make_agent("CartPole-v1", "linear", seed=0)
    agent.learn(episodes=2)
    calls = []
    monkeypatch.setattr(agent, "check_observation", lambda obs, where="": calls.append(where))
    returns = evaluate_greedy(agent, gym.make("CartPole-v1"), 2, seed=0)
    assert len(returns) == 2 and calls == []
    obs, _ = gym.make("CartPole-v1").reset(seed=0)
    assert agent.predict(obs) == (agent.greedy_action(obs), None) and calls == ["predict"]
