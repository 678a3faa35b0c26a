"""Histogram split search: trees fit on features quantized to at most 256 bins (numba).

The exact fitter (:mod:`geql.trees._kernels`) needs every feature sorted, which for GEQL's
default booster means re-sorting tens of thousands of buffered transitions after every episode;
the sort dominated a CartPole run (``benchmarks/bench_trees.py``). Here each feature is cut once
into bins (``FeatureBins``: midpoints between distinct values when there are few, quantiles
otherwise), every buffered row keeps its ``uint8`` codes, and a tree level costs one pass that
adds each row's target into its node's per-feature histogram, then a scan of the bins. The
candidate thresholds are the bin edges: for a feature with at most ``max_bins`` distinct values
the split found is the exact one, otherwise the best among the quantile cuts, as LightGBM and
scikit-learn's ``HistGradientBoostingRegressor`` do.

A split on code ``<= b`` is the split ``x <= edges[f, b]`` (codes are ``searchsorted(edges, x,
side="left")``), so a tree fit here is an ordinary tree of the flat layout and predicts raw
features like any other.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from geql.trees._kernels import NONFINITE_Y, mirror_empty_subtrees

MAX_BINS = 4096  # codes are uint8 up to 256 bins, uint16 beyond
# Rows sampled (evenly spaced, deterministic) to place the cuts.
SAMPLE_FOR_EDGES = 50_000


class FeatureBins:
    """Per-feature cut points and the ``uint8`` codes of rows under them."""

    def __init__(self, n_features: int, max_bins: int = MAX_BINS) -> None:
        if not 2 <= max_bins <= MAX_BINS:
            raise ValueError(f"max_bins must be in [2, {MAX_BINS}], got {max_bins}")
        self.n_features = int(n_features)
        self.max_bins = int(max_bins)
        # edges[f, :n_edges[f]] are feature f's cuts; the rest +inf (never a candidate).
        self.edges = np.full((self.n_features, self.max_bins - 1), np.inf)
        self.n_edges = np.zeros(self.n_features, np.int64)
        self.dtype = np.uint8 if self.max_bins <= 256 else np.uint16

    def fit(self, X: np.ndarray) -> FeatureBins:
        """Place the cuts for the rows of ``X`` (an evenly spaced sample if it is large)."""
        if len(X) > SAMPLE_FOR_EDGES:
            X = X[np.linspace(0, len(X) - 1, SAMPLE_FOR_EDGES).astype(np.int64)]
        self.edges.fill(np.inf)
        for f in range(self.n_features):
            column = X[:, f]
            column = column[np.isfinite(column)]
            distinct = np.unique(column)
            if len(distinct) <= self.max_bins:
                cuts = distinct[:-1] / 2.0 + distinct[1:] / 2.0
            else:
                levels = np.arange(1, self.max_bins) / self.max_bins
                cuts = np.unique(np.quantile(column, levels, method="inverted_cdf"))
                cuts = cuts[cuts < distinct[-1]]  # a cut above every row separates nothing
            self.edges[f, : len(cuts)] = cuts
            self.n_edges[f] = len(cuts)
        return self

    def codes(self, X: np.ndarray) -> np.ndarray:
        """``(n, n_features)`` ``uint8`` bin codes of the rows of ``X`` (finite values only)."""
        if not np.isfinite(X).all():
            raise ValueError("X contains NaN or infinity")
        out = np.empty((len(X), self.n_features), self.dtype)
        for f in range(self.n_features):
            cuts = self.edges[f, : self.n_edges[f]]
            out[:, f] = np.searchsorted(cuts, X[:, f], side="left")
        return out


@njit(cache=True)
def fit_histogram_tree_kernel(
    codes: np.ndarray,
    edges: np.ndarray,
    n_edges: np.ndarray,
    rows: np.ndarray,
    y: np.ndarray,
    fit_depth: int,
    scale: float,
    features: np.ndarray,
    thresholds: np.ndarray,
    leaves: np.ndarray,
    slot: int,
    pred_out: np.ndarray,
    l2: float = 0.0,
) -> float:
    """Fit one least-squares tree to ``y`` at rows ``rows`` of ``codes``; write it into ``slot``.

    ``y[i]`` is the target of row ``rows[i]``. A node splits where the bins give the largest
    ``S_L**2/W_L + S_R**2/W_R`` (at least one row per side), unless its targets are constant.
    Leaves are written times ``scale``; ``pred_out`` (if not empty) receives the unscaled fit at
    each of ``rows``. ``l2 > 0`` penalizes the leaves' squares as the exact kernel does (leaf
    ``sum(y) / (n + l2)``, gain ``S_L**2/(W_L + l2) + S_R**2/(W_R + l2)`` on sums centred at the
    node's mean).
    Returns the training SSE, or ``NONFINITE_Y``.
    """
    feature_out = features[slot]
    threshold_out = thresholds[slot]
    leaf_out = leaves[slot]
    m = rows.shape[0]
    n_features = codes.shape[1]
    n_internal = feature_out.shape[0]
    n_leaves = leaf_out.shape[0]
    depth = 0
    while (1 << depth) < n_leaves:
        depth += 1
    # Centre the targets: the split scores are then sums of small numbers.
    centre = 0.0
    for i in range(m):
        if not np.isfinite(y[i]):
            return NONFINITE_Y
        centre += y[i]
    centre /= max(m, 1)
    yc = np.empty(m)
    for i in range(m):
        yc[i] = y[i] - centre
    node_of = np.zeros(m, np.int64)
    split = np.zeros(n_internal, np.bool_)
    split_bin = np.zeros(n_internal, np.int64)
    n_bins = edges.shape[1] + 1
    for level in range(min(fit_depth, depth)):
        first = (1 << level) - 1
        width = 1 << level
        sums = np.zeros((width, n_features, n_bins))
        counts = np.zeros((width, n_features, n_bins))
        lo = np.full(width, np.inf)
        hi = np.full(width, -np.inf)
        for i in range(m):
            k = node_of[i] - first
            if k < 0:
                continue  # the row sits in a leaf already (its node did not split)
            row = rows[i]
            v = yc[i]
            lo[k] = min(lo[k], v)
            hi[k] = max(hi[k], v)
            for f in range(n_features):
                c = codes[row, f]
                sums[k, f, c] += v
                counts[k, f, c] += 1.0
        for k in range(width):
            node = first + k
            feature_out[node] = 0
            threshold_out[node] = np.inf
            if not hi[k] > lo[k]:
                continue
            s_total = 0.0
            w_total = 0.0
            for c in range(n_bins):
                s_total += sums[k, 0, c]
                w_total += counts[k, 0, c]
            node_mean = s_total / w_total
            best = -np.inf
            best_feature = -1
            best_bin = -1
            for f in range(n_features):
                s_left = 0.0
                w_left = 0.0
                for b in range(n_edges[f]):
                    s_left += sums[k, f, b]
                    w_left += counts[k, f, b]
                    w_right = w_total - w_left
                    if w_left <= 0.0 or w_right <= 0.0:
                        continue
                    s_right = s_total - s_left
                    if l2 == 0.0:
                        score = s_left * s_left / w_left + s_right * s_right / w_right
                    else:
                        u_left = s_left - node_mean * w_left
                        u_right = s_right - node_mean * w_right
                        score = u_left * u_left / (w_left + l2) + u_right * u_right / (w_right + l2)
                    if score > best:
                        best = score
                        best_feature = f
                        best_bin = b
            if best_feature >= 0:
                split[node] = True
                split_bin[node] = best_bin
                feature_out[node] = best_feature
                threshold_out[node] = edges[best_feature, best_bin]
        for i in range(m):
            node = node_of[i]
            if node < first:
                continue
            right = split[node] and codes[rows[i], feature_out[node]] > split_bin[node]
            node_of[i] = 2 * node + 1 + right
    # Rows of a node that stopped early walk its left branch down to a leaf.
    for i in range(m):
        node = node_of[i]
        while node < n_internal:
            node = 2 * node + 1
        node_of[i] = node
    leaf_sum = np.zeros(n_leaves)
    leaf_count = np.zeros(n_leaves)
    for i in range(m):
        j = node_of[i] - n_internal
        leaf_sum[j] += yc[i]
        leaf_count[j] += 1.0
    for j in range(n_leaves):
        if leaf_count[j] == 0:
            leaf_out[j] = 0.0
        elif l2 == 0.0:
            leaf_out[j] = centre + leaf_sum[j] / leaf_count[j]
        else:
            leaf_out[j] = (leaf_sum[j] + centre * leaf_count[j]) / (leaf_count[j] + l2)
    sse = 0.0
    for i in range(m):
        fit = leaf_out[node_of[i] - n_internal]
        sse += (y[i] - fit) ** 2
        if pred_out.shape[0] > 0:
            pred_out[i] = fit
    mirror_empty_subtrees(split, feature_out, threshold_out, leaf_out)
    for j in range(n_leaves):
        leaf_out[j] *= scale
    return sse
