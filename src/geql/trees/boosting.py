"""Friedman's least-squares gradient boosting into a :class:`TreeEnsemble`.

The ``batchboost`` baseline and the booster's distillation use it.
"""

from __future__ import annotations

import numpy as np

from geql.errors import ConfigError
from geql.trees._kernels import presort
from geql.trees.ensemble import TreeEnsemble, check_batch, target_ensemble


def gradient_boosting(
    X: object,
    y: object,
    n_trees: int,
    learning_rate: float = 0.1,
    max_depth: int = 2,
    n_outputs: int = 1,
    output: int = 0,
    ensemble: TreeEnsemble | None = None,
) -> TreeEnsemble:
    """Fit Friedman's least-squares gradient boosting.

    ``bias = mean(y)``, then ``n_trees`` trees, each fit to the current residuals and shrunk by
    ``learning_rate``.

    Matches scikit-learn's ``GradientBoostingRegressor(loss="squared_error", subsample=1.0)``
    (its ``friedman_mse`` criterion picks the same splits as plain least squares). With
    ``ensemble``, the model is added to column ``output`` of that ensemble, which should not
    already hold a model in that column: the fit ignores what the column holds.
    """
    X, y = check_batch(X, y, n_trees, max_depth)
    if not (np.isfinite(learning_rate) and learning_rate > 0):
        raise ConfigError(f"learning_rate must be > 0, got {learning_rate!r}")
    if not np.all(np.isfinite(y)):
        raise ValueError("y contains NaN or infinity")
    ensemble = target_ensemble(ensemble, X.shape[1], n_outputs, output, max_depth)
    init = float(np.mean(y))
    ensemble.bias[output] += init
    current = np.full(X.shape[0], init)
    order = presort(X)
    pred = np.empty(X.shape[0])
    for _ in range(n_trees):
        ensemble.fit_presorted(
            X, y - current, order, weight=learning_rate, output=output, max_depth=max_depth,
            pred=pred,
        )  # fmt: skip
        current += learning_rate * pred
    return ensemble
