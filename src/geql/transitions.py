"""One episode's experience, as the Q-function updates of Algorithm 1 consume it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Transitions:
    """A batch of transitions ``(x, a, r, x2, terminated)`` stored as arrays.

    ``X`` and ``X2`` are float64 feature matrices of shape ``(n, d)``; ``A`` holds int64 action
    indices, ``R`` float64 rewards and ``terminated`` bools. A transition cut by a time limit is
    *not* terminated: its target still bootstraps from ``X2``.
    """

    X: np.ndarray
    A: np.ndarray
    R: np.ndarray
    X2: np.ndarray
    terminated: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.A)
        if not (len(self.X) == len(self.R) == len(self.X2) == len(self.terminated) == n):
            raise ValueError("Transitions: X, A, R, X2 and terminated must have the same length")

    def __len__(self) -> int:
        return len(self.A)

    @staticmethod
    def concatenate(batches: list[Transitions]) -> Transitions:
        """Join several batches (e.g. the last K episodes) into one."""
        if not batches:
            raise ValueError("Transitions.concatenate needs at least one batch")
        return Transitions(
            X=np.concatenate([b.X for b in batches]),
            A=np.concatenate([b.A for b in batches]),
            R=np.concatenate([b.R for b in batches]),
            X2=np.concatenate([b.X2 for b in batches]),
            terminated=np.concatenate([b.terminated for b in batches]),
        )


def row_max(values: np.ndarray) -> np.ndarray:
    """``values.max(axis=1)`` for ``(n, n_actions)`` values, column by column.

    The same numbers; the booster takes it at every round, and numpy's reduction along a short
    last axis is the slow way to get them.
    """
    best = values[:, 0].copy()
    for column in range(1, values.shape[1]):
        np.maximum(best, values[:, column], out=best)
    return best


def row_argmax(values: np.ndarray) -> np.ndarray:
    """``values.argmax(axis=1)`` (ties to the first action), column by column, for speed."""
    best = values[:, 0].copy()
    chosen = np.zeros(len(values), dtype=np.int64)
    for column in range(1, values.shape[1]):
        better = values[:, column] > best
        chosen[better] = column
        np.maximum(best, values[:, column], out=best)
    return chosen


def td_targets(batch: Transitions, next_values: np.ndarray, gamma: float) -> np.ndarray:
    """One-step look-ahead targets ``r + gamma * (1 - terminated) * max_a' Q(x2, a')`` (Eq. 1).

    ``next_values`` is ``Q(X2)`` with shape ``(n, n_actions)``. Truncated transitions keep the
    bootstrap term; only termination removes it.
    """
    if next_values.ndim != 2 or len(next_values) != len(batch):
        raise ValueError("td_targets: next_values must have shape (len(batch), n_actions)")
    bootstrap = np.where(batch.terminated, 0.0, row_max(next_values))
    return batch.R + gamma * bootstrap
