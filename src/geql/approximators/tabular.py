"""``tabular``: a Q table for discrete states, updated online by one-step Q-learning.

The state index comes from a tabular featurizer (``x = [s]``). Unlike the function approximators,
the table learns after every transition, as tabular Q-learning does (Watkins 1989):
``Q(s, a) += alpha_t * (r + gamma * (1 - terminated) * max_a' Q(s', a') - Q(s, a))``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from geql.approximators.base import QFunction, as_matrix, check_sizes, saved_array
from geql.errors import ConfigError
from geql.registry import BuildContext
from geql.schedules import HarmonicSchedule, StepSizeParams
from geql.transitions import Transitions


@njit(cache=True)
def _q_learning_step(
    table: np.ndarray,
    s: int,
    a: int,
    r: float,
    s2: int,
    terminated: bool,
    alpha: float,
    gamma: float,
) -> None:
    bootstrap = 0.0 if terminated else gamma * table[s2].max()
    table[s, a] += alpha * (r + bootstrap - table[s, a])


class TabularQ(QFunction):
    """A ``(n_states, n_actions)`` table of action values."""

    Params = StepSizeParams

    def __init__(
        self,
        n_actions: int,
        n_states: int,
        gamma: float = 0.95,
        alpha: HarmonicSchedule | None = None,
    ) -> None:
        check_sizes(n_actions, 1, gamma)
        if n_states < 1:
            raise ConfigError(f"n_states must be >= 1, got {n_states}")
        self.n_actions = int(n_actions)
        self.n_states = int(n_states)
        self.n_features = 1
        self.gamma = float(gamma)
        self.alpha = alpha or HarmonicSchedule(0.15, 0.04)
        self.table_ = np.zeros((n_states, n_actions))

    @classmethod
    def from_params(cls, params: StepSizeParams, context: BuildContext) -> TabularQ:
        """The table for ``context``'s discrete featurizer (the registry's builder)."""
        return cls(
            context.n_actions, int(context.featurizer.n_states), context.gamma, params.alpha()
        )

    def values(self, X: np.ndarray) -> np.ndarray:
        X = as_matrix(X, 1)
        return self.table_[X[:, 0].astype(np.int64)]

    def values_row(self, x: np.ndarray) -> np.ndarray:
        return self.table_[int(x[0])]

    def observe_step(
        self, x: np.ndarray, action: int, reward: float, x2: np.ndarray, terminated: bool, t: int
    ) -> None:
        _q_learning_step(
            self.table_,
            int(x[0]),
            action,
            reward,
            int(x2[0]),
            terminated,
            self.alpha(t),
            self.gamma,
        )

    def scalars(self, t: int) -> dict[str, float]:
        """The step size of episode ``t``."""
        return {"step_size": self.alpha(t)}

    def update(self, batch: Transitions, t: int) -> None:
        """The table already learned online; the episode's batch adds nothing."""

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return {f"{prefix}table": self.table_}

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        self.table_ = saved_array(arrays, f"{prefix}table", self.table_.shape, "Q table")
