"""``linear``: per-action linear Q-function ``Q(s, a) = w_a . x + b_a``.

After each episode the weights take one pass of normalized least-mean-squares steps over that
episode's transitions, toward TD targets computed from the weights at the episode's start:
``w_a += alpha_t * (y - Q(x, a)) * x~ / |x~|^2`` with ``x~ = [x, 1]``. Normalizing by ``|x~|^2``
makes the step size scale-free (raw Blackjack sums reach 31, where a plain step of 0.15 diverges);
each step moves ``Q(x, a)`` a fraction ``alpha_t`` of the way to its target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from geql.approximators.base import (
    EpisodeWindow,
    QFunction,
    as_matrix,
    check_sizes,
    saved_array,
)
from geql.config import Interval, hyper
from geql.registry import BuildContext
from geql.schedules import HarmonicSchedule, StepSizeParams
from geql.transitions import Transitions, td_targets


@njit(cache=True)
def _nlms_pass(W: np.ndarray, X: np.ndarray, A: np.ndarray, y: np.ndarray, alpha: float) -> None:
    n, d = X.shape
    for i in range(n):
        a = A[i]
        pred = W[a, d]
        norm = 1.0
        for j in range(d):
            pred += W[a, j] * X[i, j]
            norm += X[i, j] * X[i, j]
        step = alpha * (y[i] - pred) / norm
        for j in range(d):
            W[a, j] += step * X[i, j]
        W[a, d] += step


@dataclass(frozen=True)
class LinearParams(StepSizeParams):
    """Linear Q-learning's hyperparameters (the paper's schedule by default)."""

    window: int = hyper(
        1, "fit on the latest this many episodes", interval=Interval(1, 10**8), kind=int
    )


class LinearQ(QFunction):
    """Linear Q-learning baseline, updated from the most recent episode only."""

    Params = LinearParams

    def __init__(
        self,
        n_actions: int,
        n_features: int,
        gamma: float = 0.95,
        alpha: HarmonicSchedule | None = None,
        window: int = 1,
    ) -> None:
        check_sizes(n_actions, n_features, gamma)
        self.n_actions = int(n_actions)
        self.n_features = int(n_features)
        self.gamma = float(gamma)
        self.alpha = alpha or HarmonicSchedule(0.15, 0.04)
        self.window = int(window)
        self._recent = EpisodeWindow(window)
        self.weights_ = np.zeros((n_actions, n_features + 1))  # last column: bias

    @classmethod
    def from_params(cls, params: LinearParams, context: BuildContext) -> LinearQ:
        """The linear Q-function for ``context``'s featurizer (the registry's builder)."""
        return cls(
            context.n_actions, context.n_features, context.gamma, params.alpha(), params.window
        )

    def values(self, X: np.ndarray) -> np.ndarray:
        X = as_matrix(X, self.n_features)
        return X @ self.weights_[:, :-1].T + self.weights_[:, -1]

    def values_row(self, x: np.ndarray) -> np.ndarray:
        return self.weights_[:, :-1] @ x + self.weights_[:, -1]

    def scalars(self, t: int) -> dict[str, float]:
        """The step size of episode ``t``."""
        return {"step_size": self.alpha(t)}

    def update(self, batch: Transitions, t: int) -> None:
        batch = self._recent.add(batch)
        if len(batch) == 0:
            return
        targets = td_targets(batch, self.values(batch.X2), self.gamma)
        X = np.ascontiguousarray(batch.X, dtype=np.float64)
        _nlms_pass(self.weights_, X, batch.A.astype(np.int64), targets, self.alpha(t))

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return {f"{prefix}weights": self.weights_}

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        key, shape = f"{prefix}weights", self.weights_.shape
        self.weights_ = saved_array(arrays, key, shape, "linear weights")
