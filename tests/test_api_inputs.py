"""Every bad input to the Python API is one clear line: a geql error naming the argument and value.

Issue 33's part for ``make_agent``, ``learn``, ``predict``, ``evaluate_greedy`` and the
hyperparameters' validation; and an env that emits NaN or infinity while an agent learns.
"""

from __future__ import annotations

import re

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
