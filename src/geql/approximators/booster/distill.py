"""A bounded model for long runs: the oldest trees distilled into a fixed-size part.

Once the ensemble holds ``max_trees`` small trees, its oldest half (with anything distilled
before) is replaced by ``base``, a boosted model of a few deeper trees fit to those trees' values
on a uniform sample of the states seen so far, so a run of many episodes does not read one tree
per round at every step.
"""

from __future__ import annotations

import numpy as np

from geql.trees import TreeEnsemble, gradient_boosting

# How the distilled part is fit: deeper trees, a short boosting run.
DISTILL_DEPTH = 6
DISTILL_TREES = 40
DISTILL_LEARNING_RATE = 0.3
# The states the distilled part is fit on: a uniform sample of this many of those seen.
RESERVOIR_SIZE = 5000


class Reservoir:
    """A uniform sample of every state seen (reservoir sampling), the distillation's inputs."""

    def __init__(self, n_features: int, size: int = RESERVOIR_SIZE) -> None:
        self.size = size
        # Allocated in full once: growing it by a copy per episode cost more than the sampling.
        self._store = np.empty((size, n_features))
        self._filled = 0
        self.seen = 0

    @property
    def states(self) -> np.ndarray:
        """The sample: ``(min(seen, size), n_features)``."""
        return self._store[: self._filled]

    def add(self, X: np.ndarray, rng: np.random.Generator) -> None:
        """Offer every row of ``X`` to the sample."""
        room = self.size - self._filled
        if room > 0:  # still filling: the first rows are kept as they come
            taken = min(room, len(X))
            self._store[self._filled : self._filled + taken] = X[:taken]
            self._filled += taken
            self.seen += taken
            X = X[room:]
        for x in X:
            self.seen += 1
            slot = int(rng.integers(self.seen))
            if slot < self.size:
                self._store[slot] = x


def distil(states: np.ndarray, values: np.ndarray, n_features: int) -> TreeEnsemble:
    """A fixed-size model of ``values`` (one column per action) at ``states``.

    Least-squares boosting of deeper trees, one run per action, refit from scratch each time.
    """
    n_actions = values.shape[1]
    base = TreeEnsemble(n_features, n_actions, DISTILL_DEPTH)
    for action in range(n_actions):
        gradient_boosting(
            states, values[:, action], DISTILL_TREES, DISTILL_LEARNING_RATE, DISTILL_DEPTH,
            n_outputs=n_actions, output=action, ensemble=base,
        )  # fmt: skip
    return base
