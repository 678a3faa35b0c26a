"""What an agent records per episode while it learns."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np


@dataclass
class EpisodeRecord:
    """One finished episode, handed to ``learn``'s callback."""

    index: int
    return_: float
    length: int
    wall_time: float
    info: dict[str, Any]
    extra: dict[str, float] = field(default_factory=dict)
    steps: dict[str, np.ndarray] = field(default_factory=dict)
    # CPU seconds the learning process spent on the episode (all its threads): unlike the wall
    # time, it leaves out the time spent waiting for a core while other jobs ran (not the
    # slowdown shared caches or a busy host cause). NaN where it was not measured.
    cpu_time: float = math.nan


# A callback receives each EpisodeRecord; returning False stops learning.
Callback = Callable[[EpisodeRecord], bool | None]


@dataclass
class EpisodeHistory:
    """Per-episode columns: returns, lengths, wall and CPU times and task-specific extras."""

    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    wall_times: list[float] = field(default_factory=list)
    cpu_times: list[float] = field(default_factory=list)
    extra: dict[str, list[float]] = field(default_factory=dict)
    steps: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def append(self, record: EpisodeRecord) -> None:
        self.returns.append(record.return_)
        self.lengths.append(record.length)
        self.wall_times.append(record.wall_time)
        self.cpu_times.append(record.cpu_time)
        for key, value in record.extra.items():
            self.extra.setdefault(key, []).append(value)
        for key, values in record.steps.items():
            self.steps.setdefault(key, []).append(values)

    def __len__(self) -> int:
        return len(self.returns)

    def to_dict(self) -> dict[str, np.ndarray]:
        """Column name -> 1-D array, ready for a DataFrame (``return``, ``length``, ...)."""
        columns = {
            "return": np.asarray(self.returns, dtype=np.float64),
            "length": np.asarray(self.lengths, dtype=np.int64),
            "wall_time": np.asarray(self.wall_times, dtype=np.float64),
            "cpu_time": np.asarray(self.cpu_times, dtype=np.float64),
        }
        for key, values in self.extra.items():
            if len(values) == len(self.returns):
                columns[key] = np.asarray(values, dtype=np.float64)
        for key, per_episode in self.steps.items():
            if len(per_episode) == len(self.returns):
                ragged = np.empty(len(per_episode), dtype=object)
                ragged[:] = per_episode
                columns[f"step_{key}"] = ragged
        return columns


def episode_extras(info: dict[str, Any], keys: tuple[str, ...]) -> dict[str, float]:
    """Task-specific numbers worth a column (the env's declared ``keys``) from the final info."""
    extras = {}
    for key in keys:
        if key in info:
            extras[f"final_{key}"] = float(info[key])
    return extras


class StepInfoRecorder(gym.Wrapper):
    """Keeps the numeric ``info[key]`` of every step for ``keys`` (absent keys give NaN).

    The agent wraps its env in this when per-step values are asked for; after each episode
    :meth:`pop_episode` hands back one float array per key (the reset's value first, then one
    per step) and starts afresh. Actions, observations and seeds pass through untouched.
    """

    def __init__(self, env: gym.Env, keys: tuple[str, ...]) -> None:
        super().__init__(env)
        self.keys = tuple(keys)
        self._values: dict[str, list[float]] = {key: [] for key in self.keys}

    def _keep(self, info: dict[str, Any]) -> None:
        for key in self.keys:
            self._values[key].append(float(info.get(key, np.nan)))

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._values = {key: [] for key in self.keys}
        self._keep(info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._keep(info)
        return obs, reward, terminated, truncated, info

    def pop_episode(self) -> dict[str, np.ndarray]:
        """The finished episode's values per key, and a fresh start."""
        values = {key: np.asarray(v, dtype=np.float64) for key, v in self._values.items()}
        self._values = {key: [] for key in self.keys}
        return values
