"""``TreeEnsemble``: many small regression trees in flat numpy arrays, with numba prediction.

GEQL's Q-function is a sum of depth-2 trees that grows by one tree per episode, and it is evaluated
for every action at every environment step. So all trees live in preallocated arrays of a fixed
complete layout (see :mod:`geql.trees._kernels`) that double when full, and prediction is one
numba loop over rows and trees whatever their number. Leaves are stored already multiplied by the
tree's weight: nothing needs the weight afterwards, and the hot loop then reads one array, not
two (``benchmarks/bench_trees.py`` times prediction).

The same ensemble holds the batch baselines (:mod:`geql.trees.boosting`,
:mod:`geql.trees.forest`), each optionally into one output column of a shared ensemble so that
one model per action costs one predict call.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

import numpy as np

from geql.atomic import atomic_savez
from geql.errors import ConfigError, CorruptFileError
from geql.trees._histogram import FeatureBins, fit_histogram_tree_kernel
from geql.trees._kernels import (
    NONFINITE_X,
    NONFINITE_Y,
    fit_tree_kernel,
    predict_one,
    predict_rows,
)
from geql.trees._sparse import SparseRows, boolean_order, fit_depth2_sparse

FORMAT_VERSION = 1
MAX_DEPTH_LIMIT = 16
MAX_FIT_ROWS = 2**31 - 1  # the fitter numbers rows with int32
_FLOAT64 = np.dtype(np.float64)
_KEYS = ("meta", "bias", "feature", "threshold", "leaf", "output")


def _as_float_matrix(X: object, n_features: int) -> np.ndarray:
    if type(X) is not np.ndarray or X.dtype is not _FLOAT64 or not X.flags.c_contiguous:
        X = np.ascontiguousarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != n_features:
        raise ValueError(f"X must have shape (n, {n_features}), got {X.shape}")
    return X


def _as_target(y: object, n: int, name: str = "y") -> np.ndarray:
    if type(y) is not np.ndarray or y.dtype is not _FLOAT64 or not y.flags.c_contiguous:
        y = np.ascontiguousarray(y, dtype=np.float64)
    if y.ndim != 1 or y.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},), got {y.shape}")
    return y


class TreeEnsemble:
    """A weighted sum of regression trees of depth <= ``max_depth``, over ``n_outputs`` columns.

    Each tree adds to exactly one output column; ``predict`` returns ``bias + sum of trees`` per
    column. Trees are fit with :meth:`fit_tree` (exact greedy CART) or given with :meth:`add_tree`.
    """

    def __init__(self, n_features: int, n_outputs: int = 1, max_depth: int = 2) -> None:
        for name, value, low in (("n_features", n_features, 1), ("n_outputs", n_outputs, 1)):
            if not isinstance(value, int | np.integer) or value < low:
                raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
        if not isinstance(max_depth, int | np.integer) or not 1 <= max_depth <= MAX_DEPTH_LIMIT:
            raise ConfigError(
                f"max_depth must be an integer in [1, {MAX_DEPTH_LIMIT}], got {max_depth!r}"
            )
        self.n_features = int(n_features)
        self.n_outputs = int(n_outputs)
        self.max_depth = int(max_depth)
        self._bias = np.zeros(self.n_outputs)
        self._n_trees = 0
        # Empty stand-ins for the kernel's optional arrays, made once, not at every fit.
        self._none_float = np.empty(0)
        self._none_int = np.empty((0, 0), np.int64)
        self._allocate(8)

    def _allocate(self, capacity: int) -> None:
        n_internal = (1 << self.max_depth) - 1
        feature = np.zeros((capacity, n_internal), np.int32)
        threshold = np.full((capacity, n_internal), np.inf)
        leaf = np.zeros((capacity, n_internal + 1))
        output = np.zeros(capacity, np.int32)
        if self._n_trees:
            t = self._n_trees
            feature[:t] = self._feature[:t]
            threshold[:t] = self._threshold[:t]
            leaf[:t] = self._leaf[:t]
            output[:t] = self._output[:t]
        self._feature, self._threshold, self._leaf, self._output = feature, threshold, leaf, output

    def _next_slot(self, output: int) -> int:
        if not 0 <= output < self.n_outputs:
            raise ValueError(f"output must be in [0, {self.n_outputs}), got {output}")
        if self._n_trees == self._output.shape[0]:
            self._allocate(2 * self._output.shape[0])
        return self._n_trees

    @property
    def n_trees(self) -> int:
        """How many trees the ensemble holds (over all output columns)."""
        return self._n_trees

    @property
    def bias(self) -> np.ndarray:
        """``(n_outputs,)`` float64 constant added to every prediction; may be edited in place."""
        return self._bias

    @bias.setter
    def bias(self, value: object) -> None:
        value = np.array(value, dtype=np.float64).reshape(-1)
        if value.size == 1:
            value = np.full(self.n_outputs, value[0])
        if value.shape != (self.n_outputs,) or not np.all(np.isfinite(value)):
            raise ValueError(f"bias must be {self.n_outputs} finite numbers, got {value}")
        self._bias = value

    def fit_tree(
        self,
        X: object,
        y: object,
        weight: float = 1.0,
        output: int = 0,
        sample_weight: object = None,
        max_depth: int | None = None,
        presorted: np.ndarray | None = None,
        pred: np.ndarray | None = None,
        l2_regularization: float = 0.0,
    ) -> float:
        """Fit one exact greedy least-squares tree to ``(X, y)`` and append it times ``weight``.

        The tree has depth ``<= max_depth`` (default: the ensemble's), at least one sample per
        leaf, and adds to output column ``output``. Samples of ``sample_weight`` 0 are ignored.
        ``presorted`` may be :func:`geql.trees.presort` of ``X``, computed once for many fits on
        the same rows. ``pred`` (one float64 slot per row), if given, receives the
        tree's unscaled fit at every row. ``l2_regularization`` (``lambda``, in units of sample
        weight) penalizes the leaves' squares: each leaf is ``sum(w y) / (sum(w) + lambda)`` (as
        XGBoost's ``reg_lambda`` makes it for the squared loss), so a leaf of few samples is
        shrunk towards 0 and one of many barely moves; a split maximizes the penalized gain of
        its children's departures from the node's mean, ``S_L**2/(W_L + lambda) + S_R**2/(W_R +
        lambda)`` on sums centred there (XGBoost's gain reads uncentred sums: measured worse for
        the booster, see the README). 0: plain least squares. Returns the tree's (unscaled,
        weighted) training sum of squared errors.
        """
        X = _as_float_matrix(X, self.n_features)
        n = X.shape[0]
        if n == 0:
            raise ValueError("cannot fit a tree to 0 rows")
        y = _as_target(y, n)
        if sample_weight is None:
            w = self._none_float
        else:
            w = _as_target(sample_weight, n, "sample_weight")
            if not (np.all(w >= 0) and np.isfinite(w).all() and w.sum() > 0):
                raise ValueError("sample_weight must be finite, >= 0, and not all 0")
        depth = self.max_depth
        if max_depth is not None:
            depth = int(max_depth)
            if not 1 <= depth <= self.max_depth:
                raise ConfigError(f"max_depth must be in [1, {self.max_depth}], got {max_depth}")
        order = self._none_int
        if presorted is not None:
            order = presorted
            if order.shape != (self.n_features, n) or order.dtype != np.int64:
                raise ValueError(f"presorted must be presort(X), of shape ({self.n_features}, {n})")
        if pred is not None and (
            pred.shape != (n,) or pred.dtype != np.float64 or not pred.flags.c_contiguous
        ):
            raise ValueError(f"pred must be a contiguous float64 array of shape ({n},)")
        l2 = as_penalty(l2_regularization)
        return self.fit_presorted(
            X, y, order, weight=weight, output=output, sample_weight=w, max_depth=depth,
            pred=pred, l2_regularization=l2,
        )  # fmt: skip

    def fit_presorted(
        self,
        X: np.ndarray,
        y: np.ndarray,
        order: np.ndarray,
        *,
        weight: float = 1.0,
        output: int = 0,
        sample_weight: np.ndarray | None = None,
        feature_order: np.ndarray | None = None,
        max_features: int = 0,
        max_depth: int | None = None,
        pred: np.ndarray | None = None,
        l2_regularization: float = 0.0,
    ) -> float:
        """Fit one tree to rows already checked and sorted, and append it times ``weight``.

        The batch learners' and the booster's fit, for many fits on the same rows: ``X`` is a
        C-contiguous float64 ``(n, n_features)`` array, ``y`` float64 ``(n,)``, and ``order`` is
        :func:`presort` of ``X``, computed once for all of them (nothing is converted or sorted
        here). ``sample_weight`` (float64, one per row, or ``None``) weighs the rows, as bootstrap
        counts; each split searches ``max_features`` features (0: all) in the order of that
        node's row of ``feature_order`` (``(2**depth - 1, n_features)`` int64, or ``None``);
        ``max_depth``, ``pred`` and ``l2_regularization`` as for :meth:`fit_tree` (not checked
        here). Returns the training SSE.
        """
        if not math.isfinite(weight):
            raise ValueError(f"weight must be finite, got {weight}")
        if X.shape[0] > MAX_FIT_ROWS:
            raise ValueError(f"cannot fit a tree to more than {MAX_FIT_ROWS} rows")
        t = self._next_slot(output)
        sse = fit_tree_kernel(
            X, y, self._none_float if sample_weight is None else sample_weight, order,
            self._none_int if feature_order is None else feature_order,
            max_features or self.n_features, max_depth or self.max_depth, float(weight),
            self._feature, self._threshold, self._leaf, t,
            self._none_float if pred is None else pred, as_penalty(l2_regularization),
        )  # fmt: skip
        if sse == NONFINITE_X:
            raise ValueError("X contains NaN or infinity")
        if sse == NONFINITE_Y:
            raise ValueError("y contains NaN or infinity")
        self._output[t] = output
        self._n_trees = t + 1
        return sse

    def fit_tree_binned(
        self,
        bins: FeatureBins,
        codes: np.ndarray,
        rows: np.ndarray,
        y: np.ndarray,
        weight: float = 1.0,
        output: int = 0,
        pred: np.ndarray | None = None,
        l2_regularization: float = 0.0,
    ) -> float:
        """Fit one tree by histogram split search and append it times ``weight``.

        ``codes`` are ``bins.codes(X)`` for some rows ``X``; the tree is fit to ``y[i]`` at row
        ``rows[i]`` (see :mod:`geql.trees._histogram`). ``pred`` (if given, one slot per row of
        ``rows``) receives the unscaled fit; ``l2_regularization`` as for :meth:`fit_tree`.
        Returns the training SSE.
        """
        if bins.n_features != self.n_features or codes.shape[1:] != (self.n_features,):
            raise ValueError(f"codes must have {self.n_features} features")
        if codes.dtype != bins.dtype or rows.dtype != np.int64 or len(rows) != len(y):
            raise ValueError("codes must be bins.codes(X), rows int64 and one target per row")
        if len(rows) == 0:
            raise ValueError("cannot fit a tree to 0 rows")
        if not math.isfinite(weight):
            raise ValueError(f"weight must be finite, got {weight}")
        t = self._next_slot(output)
        sse = fit_histogram_tree_kernel(
            codes, bins.edges, bins.n_edges, rows, np.ascontiguousarray(y, dtype=np.float64),
            self.max_depth, float(weight), self._feature, self._threshold, self._leaf, t,
            self._none_float if pred is None else pred, as_penalty(l2_regularization),
        )  # fmt: skip
        if sse == NONFINITE_Y:
            raise ValueError("y contains NaN or infinity")
        self._output[t] = output
        self._n_trees = t + 1
        return sse

    def fit_tree_sparse(
        self,
        X: np.ndarray,
        members: np.ndarray,
        y: np.ndarray,
        rows: SparseRows,
        dense_order: np.ndarray,
        *,
        weight: float = 1.0,
        output: int = 0,
        pred: np.ndarray | None = None,
        l2_regularization: float = 0.0,
    ) -> float:
        """Fit a depth-2 tree to ``y[i]`` at rows ``members[i]`` of ``X``, boolean features sparse.

        The tree :meth:`fit_tree` fits to ``X[members]`` (presorted, unit weights, depth 2), bit
        for bit (:mod:`geql.trees._sparse`). ``rows`` describes ``X``'s boolean features and
        their ones; ``dense_order`` (``(len(rows.dense), len(members))`` int64) is the stable
        order of ``members``' positions by each of the other features (``presort`` of
        ``X[members][:, rows.dense]``). ``members`` are increasing; nothing else is checked.
        Returns the training SSE.
        """
        if self.max_depth != 2:
            raise ConfigError("the sparse fitter fits depth-2 trees only")
        if not math.isfinite(weight):
            raise ValueError(f"weight must be finite, got {weight}")
        if len(members) == 0:
            raise ValueError("cannot fit a tree to 0 rows")
        X = _as_float_matrix(X, self.n_features)
        if rows.boolean[0]:
            order0 = boolean_order(X, members, 0)
        else:
            order0 = dense_order[0]
        t = self._next_slot(output)
        sse = fit_depth2_sparse(
            X, members, y, rows.boolean, rows.indptr, rows.indices, rows.dense, dense_order,
            order0, as_penalty(l2_regularization), float(weight), self._feature[t],
            self._threshold[t], self._leaf[t], self._none_float if pred is None else pred,
        )  # fmt: skip
        if sse == NONFINITE_X:
            raise ValueError("X contains NaN or infinity")
        if sse == NONFINITE_Y:
            raise ValueError("y contains NaN or infinity")
        self._output[t] = output
        self._n_trees = t + 1
        return sse

    def add_tree(
        self,
        feature: object,
        threshold: object,
        leaf_value: object,
        weight: float = 1.0,
        output: int = 0,
    ) -> None:
        """Append a tree given in the complete layout.

        ``2**max_depth - 1`` (feature, threshold) pairs in breadth-first order and
        ``2**max_depth`` leaf values (a row goes right when ``x[feature] > threshold``;
        ``threshold = inf`` sends every row left).
        """
        n_internal = (1 << self.max_depth) - 1
        feature = np.asarray(feature)
        threshold = np.asarray(threshold, dtype=np.float64)
        leaf_value = np.asarray(leaf_value, dtype=np.float64) * float(weight)
        if feature.shape != (n_internal,) or threshold.shape != (n_internal,):
            raise ValueError(f"feature and threshold must have shape ({n_internal},)")
        if leaf_value.shape != (n_internal + 1,):
            raise ValueError(f"leaf_value must have shape ({n_internal + 1},)")
        _check_tree_values(feature, threshold, leaf_value, self.n_features, ValueError)
        t = self._next_slot(output)
        self._feature[t] = feature
        self._threshold[t] = threshold
        self._leaf[t] = leaf_value
        self._output[t] = output
        self._n_trees = t + 1

    def tree(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Copies of tree ``index``: (feature, threshold, weighted leaf values, output column)."""
        if not 0 <= index < self._n_trees:
            raise IndexError(f"tree index {index} out of range for {self._n_trees} trees")
        return (
            self._feature[index].copy(),
            self._threshold[index].copy(),
            self._leaf[index].copy(),
            int(self._output[index]),
        )

    def predict(self, X: object, n_trees: int | None = None) -> np.ndarray:
        """``(n, n_features)`` rows -> ``(n, n_outputs)`` float64 predictions.

        With ``n_trees``, only the first ``n_trees`` trees are summed: the ensemble as it was when
        it held that many (a frozen target network costs no copy). Rows are not checked for NaN
        (this is the hot path); a NaN feature goes left.
        """
        count = self._n_trees if n_trees is None else int(n_trees)
        if not 0 <= count <= self._n_trees:
            raise ValueError(f"n_trees must be in [0, {self._n_trees}], got {n_trees}")
        return self.predict_range(X, 0, count)

    def predict_with_prefix(self, X: object, prefix: int) -> tuple[np.ndarray, np.ndarray]:
        """``(predict(X), predict(X, n_trees=prefix))`` in one pass over the trees.

        The ensemble and its frozen first ``prefix`` trees (a target network) at the same rows for
        the price of the whole ensemble alone; both equal the two calls to the last bit.
        """
        X = _as_float_matrix(X, self.n_features)
        if not 0 <= prefix <= self._n_trees:
            raise ValueError(f"prefix must be in [0, {self._n_trees}], got {prefix}")
        out = np.empty((X.shape[0], self.n_outputs))
        first = np.empty_like(out)
        predict_rows(
            X, self._feature, self._threshold, self._leaf, self._output,
            self._n_trees, self.max_depth, self._bias, out, prefix, first,
        )  # fmt: skip
        return out, first

    def predict_range(self, X: object, start: int, stop: int, bias: bool = True) -> np.ndarray:
        """Like :meth:`predict`, summing only trees ``start .. stop-1`` (and the bias if ``bias``).

        That is what a few new trees add, or the ensemble as it was when it held ``stop`` trees.
        """
        X = _as_float_matrix(X, self.n_features)
        if not 0 <= start <= stop <= self._n_trees:
            raise ValueError(f"tree range [{start}, {stop}) is outside [0, {self._n_trees}]")
        out = np.empty((X.shape[0], self.n_outputs))
        base = self._bias if bias else np.zeros(self.n_outputs)
        predict_rows(
            X, self._feature[start:], self._threshold[start:], self._leaf[start:],
            self._output[start:], stop - start, self.max_depth, base, out, -1, out,
        )  # fmt: skip
        return out

    def discard_first(self, count: int) -> None:
        """Drop the oldest ``count`` trees (the caller keeps what they added some other way)."""
        if not 0 <= count <= self._n_trees:
            raise ValueError(f"cannot discard {count} of {self._n_trees} trees")
        keep = self._n_trees - count
        for array in (self._feature, self._threshold, self._leaf, self._output):
            array[:keep] = array[count : self._n_trees].copy()
        self._n_trees = keep

    def predict_row(self, x: object, n_trees: int | None = None) -> np.ndarray:
        """One ``(n_features,)`` row -> ``(n_outputs,)``; the cheapest call for a single state.

        With ``n_trees``, only the first ``n_trees`` trees are summed (as :meth:`predict`).
        """
        if type(x) is not np.ndarray or x.dtype is not _FLOAT64:
            x = np.ascontiguousarray(x, dtype=np.float64)
        if x.shape != (self.n_features,):
            raise ValueError(f"x must have shape ({self.n_features},), got {x.shape}")
        count = self._n_trees
        if n_trees is not None:
            count = int(n_trees)
            if not 0 <= count <= self._n_trees:
                raise ValueError(f"n_trees must be in [0, {self._n_trees}], got {n_trees}")
        return predict_one(
            x, self._feature, self._threshold, self._leaf, self._output,
            count, self.max_depth, self._bias,
        )  # fmt: skip

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The ensemble as plain arrays, keys prefixed by ``prefix`` (to embed in a larger .npz)."""
        t = self._n_trees
        meta = np.array([FORMAT_VERSION, self.n_features, self.n_outputs, self.max_depth], np.int64)
        arrays = {
            "meta": meta,
            "bias": self._bias.copy(),
            "feature": self._feature[:t].copy(),
            "threshold": self._threshold[:t].copy(),
            "leaf": self._leaf[:t].copy(),
            "output": self._output[:t].copy(),
        }
        return {prefix + key: value for key, value in arrays.items()}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str = "") -> TreeEnsemble:
        """Rebuild an ensemble from :meth:`to_arrays` output.

        Raises ``CorruptFileError`` if the arrays are missing, of the wrong shape or type, or hold
        out-of-range values.
        """
        missing = [prefix + key for key in _KEYS if prefix + key not in arrays]
        if missing:
            raise CorruptFileError(f"tree ensemble arrays missing: {', '.join(missing)}")
        a = {key: np.asarray(arrays[prefix + key]) for key in _KEYS}
        meta = a["meta"]
        if meta.shape != (4,) or meta.dtype.kind not in "iu":
            raise CorruptFileError(f"{prefix}meta must be 4 integers, got {meta.dtype}{meta.shape}")
        version, n_features, n_outputs, max_depth = (int(v) for v in meta)
        if version != FORMAT_VERSION:
            raise CorruptFileError(f"unknown tree ensemble format version {version}")
        try:
            ensemble = cls(n_features, n_outputs, max_depth)
        except ConfigError as err:
            raise CorruptFileError(f"invalid tree ensemble sizes: {err}") from None
        n_internal = (1 << max_depth) - 1
        n_trees = a["output"].shape[0] if a["output"].ndim == 1 else -1
        expected = {
            "bias": ((n_outputs,), "f"),
            "feature": ((n_trees, n_internal), "iu"),
            "threshold": ((n_trees, n_internal), "f"),
            "leaf": ((n_trees, n_internal + 1), "f"),
            "output": ((n_trees,), "iu"),
        }
        for key, (shape, kinds) in expected.items():
            if a[key].shape != shape or a[key].dtype.kind not in kinds:
                raise CorruptFileError(
                    f"{prefix}{key} has dtype {a[key].dtype} and shape {a[key].shape}, "
                    f"expected shape {shape}"
                )
        _check_tree_values(a["feature"], a["threshold"], a["leaf"], n_features, CorruptFileError)
        if not (np.all(a["output"] >= 0) and np.all(a["output"] < n_outputs)):
            raise CorruptFileError(f"{prefix}output has columns outside [0, {n_outputs})")
        if not np.all(np.isfinite(a["bias"])):
            raise CorruptFileError(f"{prefix}bias is not finite")
        ensemble._bias = a["bias"].astype(np.float64)
        ensemble._allocate(max(8, n_trees))
        ensemble._feature[:n_trees] = a["feature"]
        ensemble._threshold[:n_trees] = a["threshold"]
        ensemble._leaf[:n_trees] = a["leaf"]
        ensemble._output[:n_trees] = a["output"]
        ensemble._n_trees = n_trees
        return ensemble

    def save(self, path: str | os.PathLike) -> None:
        """Write the ensemble to ``path`` as an uncompressed .npz (no pickle), atomically."""
        atomic_savez(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> TreeEnsemble:
        """Read an ensemble written by :meth:`save`; any damage raises ``CorruptFileError``."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {key: npz[key] for key in npz.files}
        except FileNotFoundError:
            raise CorruptFileError(f"{path}: no such tree ensemble file") from None
        except Exception as err:  # numpy/zipfile/zlib raise many kinds on damaged files
            raise CorruptFileError(f"{path}: not a readable .npz file ({err})") from None
        try:
            return cls.from_arrays(arrays)
        except CorruptFileError as err:
            raise CorruptFileError(f"{path}: {err}") from None

    def copy(self) -> TreeEnsemble:
        """An independent deep copy."""
        return TreeEnsemble.from_arrays(self.to_arrays())

    def __repr__(self) -> str:
        return (
            f"TreeEnsemble(n_features={self.n_features}, n_outputs={self.n_outputs}, "
            f"max_depth={self.max_depth}, n_trees={self._n_trees})"
        )


def as_penalty(value: object) -> float:
    """An L2 penalty: a finite float >= 0."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(f"l2_regularization must be a number >= 0, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ConfigError(f"l2_regularization must be finite and >= 0, got {value!r}")
    return float(value)


def _check_tree_values(feature, threshold, leaf, n_features, error) -> None:
    """Reject trees that would read outside a row or predict NaN."""
    if feature.dtype.kind not in "iu" or not (
        np.all(feature >= 0) and np.all(feature < n_features)
    ):
        raise error(f"tree features must be integers in [0, {n_features})")
    if np.isnan(threshold).any():
        raise error("tree thresholds must not be NaN")
    if not np.all(np.isfinite(leaf)):
        raise error("tree leaf values must be finite")


def check_batch(
    X: object, y: object, n_trees: int, max_depth: int
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a batch learner's inputs; return ``X`` and ``y`` as float arrays."""
    X = np.asarray(X)
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise ValueError(f"X must be a non-empty 2-D array, got shape {X.shape}")
    X = _as_float_matrix(X, X.shape[1])
    y = _as_target(y, X.shape[0])
    if not isinstance(n_trees, int | np.integer) or n_trees < 0:
        raise ConfigError(f"n_trees must be an integer >= 0, got {n_trees!r}")
    if not isinstance(max_depth, int | np.integer) or max_depth < 1:
        raise ConfigError(f"max_depth must be an integer >= 1, got {max_depth!r}")
    return X, y


def target_ensemble(ensemble, n_features, n_outputs, output, max_depth) -> TreeEnsemble:
    """The ensemble a batch learner fits into: ``ensemble`` checked, or a new one."""
    if ensemble is None:
        ensemble = TreeEnsemble(n_features, n_outputs, max_depth)
    elif ensemble.n_features != n_features:
        raise ConfigError(f"ensemble has {ensemble.n_features} features, X has {n_features}")
    elif max_depth > ensemble.max_depth:
        raise ConfigError(f"max_depth {max_depth} exceeds the ensemble's {ensemble.max_depth}")
    if not 0 <= output < ensemble.n_outputs:
        raise ConfigError(f"output must be in [0, {ensemble.n_outputs}), got {output}")
    return ensemble
