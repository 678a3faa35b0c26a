"""What an agent records per episode while it learns."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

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


# A callback receives each EpisodeRecord; returning False stops learning.
Callback = Callable[[EpisodeRecord], bool | None]


@dataclass
class EpisodeHistory:
    """Per-episode columns: returns, lengths, wall times and task-specific extras."""

    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    wall_times: list[float] = field(default_factory=list)
    extra: dict[str, list[float]] = field(default_factory=dict)

    def append(self, record: EpisodeRecord) -> None:
        self.returns.append(record.return_)
        self.lengths.append(record.length)
        self.wall_times.append(record.wall_time)
        for key, value in record.extra.items():
            self.extra.setdefault(key, []).append(value)

    def __len__(self) -> int:
        return len(self.returns)

    def to_dict(self) -> dict[str, np.ndarray]:
        """Column name -> 1-D array, ready for a DataFrame (``return``, ``length``, ...)."""
        columns = {
            "return": np.asarray(self.returns, dtype=np.float64),
            "length": np.asarray(self.lengths, dtype=np.int64),
            "wall_time": np.asarray(self.wall_times, dtype=np.float64),
        }
        for key, values in self.extra.items():
            if len(values) == len(self.returns):
                columns[key] = np.asarray(values, dtype=np.float64)
        return columns


def episode_extras(info: dict[str, Any], keys: tuple[str, ...]) -> dict[str, float]:
    """Task-specific numbers worth a column (the env's declared ``keys``) from the final info."""
    extras = {}
    for key in keys:
        if key in info:
            extras[f"final_{key}"] = float(info[key])
    return extras
