"""``batchboost`` and ``forest``: batch tree ensembles retrained from scratch (Fitted-Q-like).

Every ``retrain_every`` episodes the model is thrown away and refit on the last ``batch_window``
episodes' transitions, with targets ``r + gamma * (1 - terminated) * max_a' Q_prev(s', a')`` from
the model being replaced (one Fitted Q-Iteration step per retrain, Ernst et al. 2005). Between
retrains the model does not change. Each action gets its own ensemble of ``n_trees`` depth-``d``
trees: ``batchboost`` by least-squares gradient boosting, ``forest`` by bagging. ``n_trees``
defaults to the number of episodes of the run, the most trees the booster grows per action.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from geql import trees
from geql.approximators.base import QFunction, as_matrix, check_sizes
from geql.config import Interval, hyper
from geql.errors import ConfigError
from geql.registry import BuildContext
from geql.transitions import Transitions, td_targets
from geql.trees import TreeEnsemble

METHODS = ("batchboost", "forest")


@dataclass(frozen=True)
class BatchParams:
    """The batch learners' hyperparameters (the paper: retrain every 50 on the last 50)."""

    retrain_every: int = hyper(
        50, "retrain every this many episodes", interval=Interval(1, 10**6), kind=int
    )
    batch_window: int = hyper(
        50, "retrain on the latest this many episodes", interval=Interval(1, 10**6), kind=int
    )
    n_trees: int | None = hyper(
        None,
        "trees per action (None: as many as episodes)",
        interval=Interval(1, 10**6),
        kind=int,
        nullable=True,
    )
    max_depth: int = hyper(
        2, "depth of each tree", interval=Interval(1, 20), kind=int, search=(1, 6)
    )
    learning_rate: float = hyper(0.1, "batchboost's shrinkage", interval=Interval(0, 1, "right"))


class BatchTreeQ(QFunction):
    """Q-function retrained in batch every ``retrain_every`` episodes."""

    Params = BatchParams
    method_name = "batchboost"

    def __init__(
        self,
        n_actions: int,
        n_features: int,
        method: str = "batchboost",
        gamma: float = 0.95,
        retrain_every: int = 50,
        batch_window: int = 50,
        n_trees: int | None = None,
        max_depth: int = 2,
        learning_rate: float = 0.1,
        seed: int | np.random.SeedSequence | None = None,
    ) -> None:
        check_sizes(n_actions, n_features, gamma)
        if method not in METHODS:
            raise ConfigError(f"method must be one of {METHODS}, got {method!r}")
        if retrain_every < 1 or batch_window < 1:
            raise ConfigError("retrain_every and batch_window must be >= 1 episodes")
        if n_trees is not None and n_trees < 1:
            raise ConfigError(f"n_trees must be >= 1, got {n_trees}")
        if max_depth < 1:
            raise ConfigError(f"max_depth must be >= 1, got {max_depth}")
        if not 0.0 < learning_rate <= 1.0:
            raise ConfigError(f"learning_rate must be in (0, 1], got {learning_rate}")
        self.n_actions = int(n_actions)
        self.n_features = int(n_features)
        self.method = method
        self.gamma = float(gamma)
        self.retrain_every = int(retrain_every)
        self.batch_window = int(batch_window)
        self.n_trees = n_trees
        self.max_depth = int(max_depth)
        self.learning_rate = float(learning_rate)
        self.planned_episodes = 500
        self._rng = np.random.default_rng(seed)
        self._window: deque[Transitions] = deque(maxlen=self.batch_window)
        self.episodes_seen_ = 0
        self.ensemble_ = TreeEnsemble(n_features, n_outputs=n_actions, max_depth=max_depth)

    @classmethod
    def from_params(cls, params: BatchParams, context: BuildContext) -> BatchTreeQ:
        """A batch learner for ``context``'s featurizer (the registry's builder)."""
        return cls(
            context.n_actions,
            context.n_features,
            cls.method_name,
            context.gamma,
            params.retrain_every,
            params.batch_window,
            params.n_trees,
            params.max_depth,
            params.learning_rate,
            seed=context.seed_sequence(7),
        )

    def plan(self, episodes: int) -> None:
        self.planned_episodes = episodes

    def values(self, X: np.ndarray) -> np.ndarray:
        return self.ensemble_.predict(as_matrix(X, self.n_features))

    def values_row(self, x: np.ndarray) -> np.ndarray:
        return self.ensemble_.predict_row(x)

    def scalars(self, t: int) -> dict[str, float]:
        """How many trees the current batch model holds (0 before its first retrain)."""
        return {"trees": float(self.ensemble_.n_trees)}

    def update(self, batch: Transitions, t: int) -> None:
        self._window.append(batch)
        self.episodes_seen_ += 1
        if self.episodes_seen_ % self.retrain_every == 0:
            self.retrain()

    def retrain(self) -> None:
        """One Fitted-Q step: refit every action's ensemble on the window's TD targets."""
        data = Transitions.concatenate(list(self._window))
        if len(data) == 0:
            return
        targets = td_targets(data, self.values(data.X2), self.gamma)
        n_trees = self.n_trees or self.planned_episodes
        self.n_trees_per_action_ = n_trees
        fresh = TreeEnsemble(self.n_features, n_outputs=self.n_actions, max_depth=self.max_depth)
        for action in range(self.n_actions):
            rows = data.A == action
            if not rows.any():
                continue
            X, y = np.ascontiguousarray(data.X[rows]), targets[rows]
            if self.method == "batchboost":
                trees.gradient_boosting(
                    X,
                    y,
                    n_trees,
                    learning_rate=self.learning_rate,
                    max_depth=self.max_depth,
                    n_outputs=self.n_actions,
                    output=action,
                    ensemble=fresh,
                )
            else:
                trees.random_forest(
                    X,
                    y,
                    n_trees,
                    max_depth=self.max_depth,
                    rng=self._rng,
                    n_outputs=self.n_actions,
                    output=action,
                    ensemble=fresh,
                )
        self.ensemble_ = fresh

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return self.ensemble_.to_arrays(f"{prefix}ensemble_")

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        ensemble = TreeEnsemble.from_arrays(arrays, f"{prefix}ensemble_")
        if (ensemble.n_features, ensemble.n_outputs) != (self.n_features, self.n_actions):
            raise ConfigError("saved batch ensemble does not match the agent's feature sizes")
        self.ensemble_ = ensemble


class BatchBoostQ(BatchTreeQ):
    """``batchboost``: each retrain fits a gradient-boosted ensemble per action."""

    method_name = "batchboost"


class ForestQ(BatchTreeQ):
    """``forest``: each retrain fits a random forest per action."""

    method_name = "forest"
