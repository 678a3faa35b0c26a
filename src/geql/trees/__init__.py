"""Regression trees for GEQL: numba kernels behind a small public API.

- :mod:`geql.trees._kernels`: fitting and prediction kernels (numba) over a flat tree layout;
- :mod:`geql.trees.ensemble`: :class:`TreeEnsemble`, many small trees in flat arrays;
- :mod:`geql.trees.boosting`: :func:`gradient_boosting` (least squares);
- :mod:`geql.trees.forest`: :func:`random_forest` (bagged trees).

The model is scikit-learn's ``tree/_classes.py`` over its compiled ``_tree``.
"""

from geql.trees.boosting import gradient_boosting
from geql.trees.ensemble import TreeEnsemble
from geql.trees.forest import random_forest

__all__ = ["TreeEnsemble", "gradient_boosting", "random_forest"]
