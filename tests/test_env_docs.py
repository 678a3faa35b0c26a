"""Each registered environment documents itself under Gymnasium's fixed headings."""

from __future__ import annotations

import gymnasium as gym
import pytest

import geql.envs  # noqa: F401  (registers the geql/... ids)
from geql.envs.registration import ENV_IDS

HEADINGS = (
    "Description",
    "Action Space",
    "Observation Space",
    "Rewards",
    "Starting State",
    "Episode End",
    "Arguments",
    "Version History",
)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_class_docstring_has_the_headings_in_order(env_id: str) -> None:
    env = gym.make(env_id)
    try:
        doc = type(env.unwrapped).__doc__
    finally:
        env.close()
    assert doc
    lines = [line.strip() for line in doc.splitlines()]
    position = -1
    for heading in HEADINGS:
        # A numpydoc section: the heading on its own line, underlined by as many dashes.
        found = [
            i
            for i in range(len(lines) - 1)
            if lines[i] == heading and lines[i + 1] == "-" * len(heading)
        ]
        assert found, f"{env_id}: no {heading!r} section"
        assert found[0] > position, f"{env_id}: {heading!r} is out of order"
        position = found[0]
