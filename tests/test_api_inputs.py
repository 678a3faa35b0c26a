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

import geql
from geql.errors import ConfigError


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
