"""Bagged regression trees into a :class:`TreeEnsemble` (the ``forest`` baseline)."""

from __future__ import annotations

import numpy as np

from geql.errors import ConfigError
from geql.trees._kernels import presort
from geql.trees.ensemble import TreeEnsemble, check_batch, target_ensemble


def random_forest(
    X: object,
    y: object,
    n_trees: int,
    max_depth: int = 2,
    *,
    rng: np.random.Generator,
    max_features: float = 1.0,
    n_outputs: int = 1,
    output: int = 0,
    ensemble: TreeEnsemble | None = None,
) -> TreeEnsemble:
    """Fit bagged regression trees.

    Each tree is fit on a bootstrap sample drawn with ``rng``, with weight ``1/n_trees``; each
    split searches ``max(1, int(max_features * n_features))`` features drawn
    at random (more when drawn ones are constant), as scikit-learn's ``RandomForestRegressor``.

    With ``ensemble``, the forest is added to column ``output`` of that ensemble.
    """
    X, y = check_batch(X, y, n_trees, max_depth)
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not (isinstance(max_features, float | int) and 0 < max_features <= 1):
        raise ConfigError(f"max_features must be a fraction in (0, 1], got {max_features!r}")
    ensemble = target_ensemble(ensemble, X.shape[1], n_outputs, output, max_depth)
    n, n_features = X.shape
    n_drawn = max(1, int(max_features * n_features))
    n_internal = (1 << max_depth) - 1
    order = presort(X)
    for _ in range(n_trees):
        counts = np.bincount(rng.integers(0, n, n), minlength=n).astype(np.float64)
        if n_drawn < n_features:
            feature_order = np.argsort(rng.random((n_internal, n_features)), axis=1)
        else:
            feature_order = None
        ensemble.fit_presorted(
            X, y, order, weight=1.0 / n_trees, output=output, sample_weight=counts,
            feature_order=feature_order, max_features=n_drawn, max_depth=max_depth,
        )  # fmt: skip
    return ensemble
