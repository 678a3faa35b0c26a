"""``booster``: GEQL's incremental gradient-boosted Q-function (paper section 3.2, Eq. 2).

After every episode one small regression tree ``h`` is fit to that episode's TD residuals
``y_i - Q(s_i, a_i)`` with ``y_i = r_i + gamma * max_a' Q(s_{i+1}, a')`` and added as
``Q <- Q + alpha_t h``. The episode's data is then discarded.

How the action enters the weak regressor ``h(s, a)`` (the paper leaves it open):

- ``"per_action"`` (default): ``h`` is one depth-``d`` tree per action taken in the episode,
  each fit to the residuals of that action's transitions; ``h(s, a)`` reads the tree of ``a``.
- ``"feature"``: one tree per episode over ``[x, onehot(a)]``, so the tree itself decides whether
  to spend a split on the action.

Measured on Blackjack (20 seeds x 500 episodes, epsilon-uniform): ``per_action`` -0.199 mean
return, ``feature`` -0.412. A one-row tree is a constant, and under ``feature`` that constant
moves every action's value at once, so the greedy choice stops depending on what was learned.

``window`` (default 1, Algorithm 1 as written) fits each tree to the residuals of the last
``window`` episodes instead of the last one, recomputed under the current ``Q``. Blackjack's
episodes are one or two steps long, so with ``window=1`` almost every tree is fit to a single
row: a constant shift of one action's value everywhere. The README's reproduction notes give the
measurements behind the window the Blackjack experiment uses;
``benchmarks/ablation_booster.py`` measures both encodings and the window side by side.
"""

from __future__ import annotations

import numpy as np

from geql.approximators.base import EpisodeWindow, as_matrix, check_sizes
from geql.errors import ConfigError
from geql.schedules import HarmonicSchedule
from geql.transitions import Transitions, td_targets
from geql.trees import TreeEnsemble

ACTION_ENCODINGS = ("per_action", "feature")


class BoostedQ:
    """Q-function as a growing additive ensemble of small trees (GEQL)."""

    online = False

    def __init__(
        self,
        n_actions: int,
        n_features: int,
        gamma: float = 0.95,
        alpha: HarmonicSchedule | None = None,
        max_depth: int = 2,
        action_encoding: str = "per_action",
        window: int = 1,
    ) -> None:
        check_sizes(n_actions, n_features, gamma)
        if max_depth < 1:
            raise ConfigError(f"max_depth must be >= 1, got {max_depth}")
        if action_encoding not in ACTION_ENCODINGS:
            raise ConfigError(
                f"action_encoding must be one of {ACTION_ENCODINGS}, got {action_encoding!r}"
            )
        self.n_actions = int(n_actions)
        self.n_features = int(n_features)
        self.gamma = float(gamma)
        self.alpha = alpha or HarmonicSchedule(0.15, 0.04)
        self.max_depth = int(max_depth)
        self.action_encoding = action_encoding
        self.window = int(window)
        self._recent = EpisodeWindow(window)
        if action_encoding == "per_action":
            self.ensemble_ = TreeEnsemble(n_features, n_outputs=n_actions, max_depth=max_depth)
        else:
            self.ensemble_ = TreeEnsemble(n_features + n_actions, n_outputs=1, max_depth=max_depth)
            self._eye = np.eye(n_actions)

    @property
    def n_trees(self) -> int:
        return self.ensemble_.n_trees

    def _with_actions(self, X: np.ndarray) -> np.ndarray:
        """Rows ``[x, onehot(a)]`` for every row of ``X`` and every action, action-major."""
        n = len(X)
        tiled = np.tile(X, (self.n_actions, 1))
        onehots = np.repeat(self._eye, n, axis=0)
        return np.hstack([tiled, onehots])

    def values(self, X: np.ndarray) -> np.ndarray:
        X = as_matrix(X, self.n_features)
        if self.action_encoding == "per_action":
            return self.ensemble_.predict(X)
        flat = self.ensemble_.predict(self._with_actions(X))[:, 0]
        return flat.reshape(self.n_actions, len(X)).T.copy()

    def values_row(self, x: np.ndarray) -> np.ndarray:
        if self.action_encoding == "per_action":
            return self.ensemble_.predict_row(x)
        return self.values(x.reshape(1, -1))[0]

    def update(self, batch: Transitions, t: int) -> None:
        """Fit ``h`` to the episode's TD residuals (Eq. 2) and add it with weight ``alpha_t``."""
        batch = self._recent.add(batch)
        if len(batch) == 0:
            return
        targets = td_targets(batch, self.values(batch.X2), self.gamma)
        current = self.values(batch.X)[np.arange(len(batch)), batch.A]
        residuals = targets - current
        alpha_t = self.alpha(t)
        if self.action_encoding == "per_action":
            for action in np.unique(batch.A):
                rows = batch.A == action
                self.ensemble_.fit_tree(
                    batch.X[rows], residuals[rows], weight=alpha_t, output=int(action)
                )
        else:
            X_sa = np.hstack([batch.X, self._eye[batch.A]])
            self.ensemble_.fit_tree(X_sa, residuals, weight=alpha_t, output=0)

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return self.ensemble_.to_arrays(f"{prefix}ensemble_")

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        ensemble = TreeEnsemble.from_arrays(arrays, f"{prefix}ensemble_")
        if (ensemble.n_features, ensemble.n_outputs) != (
            self.ensemble_.n_features,
            self.ensemble_.n_outputs,
        ):
            raise ConfigError("saved booster ensemble does not match the agent's feature sizes")
        self.ensemble_ = ensemble
