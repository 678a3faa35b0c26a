"""Regression trees for GEQL: numba kernels behind a small public API.

- :class:`TreeEnsemble` (:mod:`geql.trees.ensemble`): many small trees in flat arrays, fit one at a
  time (:meth:`~TreeEnsemble.fit_tree` checks its inputs; :meth:`~TreeEnsemble.fit_presorted` takes
  rows already checked and sorted once, for many fits on the same rows;
  :meth:`~TreeEnsemble.fit_tree_binned` searches histogram splits;
  :meth:`~TreeEnsemble.fit_tree_sparse` reads boolean features from their ones,
  :class:`SparseRows`, and fits :meth:`~TreeEnsemble.fit_tree`'s depth-2 tree bit for bit);
- :func:`presort`, :func:`slide_presort`, :func:`split_presort`: the stable column sorts that
  :meth:`~TreeEnsemble.fit_presorted` reads, made once and kept up to date as rows come and go;
- :class:`FeatureBins` (at most :data:`MAX_BINS` bins per feature): the cuts and codes that
  :meth:`~TreeEnsemble.fit_tree_binned` reads;
- :func:`gradient_boosting` (least squares) and :func:`random_forest` (bagged trees).

Nothing outside this package imports its private modules (``_kernels``, ``_histogram``). The
model is scikit-learn's ``tree/_classes.py`` over its compiled ``_tree``.
"""

from geql.trees._histogram import MAX_BINS, FeatureBins
from geql.trees._kernels import presort, slide_presort, split_presort
from geql.trees._sparse import SparseRows, boolean_features
from geql.trees.boosting import gradient_boosting
from geql.trees.ensemble import TreeEnsemble, as_penalty
from geql.trees.forest import random_forest

__all__ = [
    "MAX_BINS",
    "FeatureBins",
    "SparseRows",
    "TreeEnsemble",
    "as_penalty",
    "boolean_features",
    "gradient_boosting",
    "presort",
    "random_forest",
    "slide_presort",
    "split_presort",
]
