"""Depth-2 trees on boolean features from their nonzeros: the exact fitter's trees, bit for bit.

For a feature whose values are 0 and 1 the exact fitter (:func:`geql.trees._kernels._fit_depth2`)
has one candidate per node, ``x <= 0.5``, and scans every row of the node to sum the residuals
of its zeros. The sum over its ones is the same information from far fewer rows (MinAtar's
frames have a handful of ones among 400 features): here each node's sums over the ones of every
boolean feature come from one pass over the rows' nonzeros (a CSR list), and ``total - ones``
stands for the zeros' sum, as LightGBM and XGBoost build a sparse feature's histogram.

The two sums are rounded differently, and the fitter keeps the best split by comparing each
candidate, in feature order, with the best so far. So a candidate is only dismissed from its
sparse sums when a bound on every rounding proves that the exact fitter's comparison would
dismiss it too; otherwise its zeros are summed as the exact fitter sums them (one pass over the
node's rows) and compared exactly. By induction over the candidates the running best is the
exact fitter's at every step: the same features, thresholds and leaves, to the last bit. Few
candidates need the exact pass (those that come near the running best: a handful per node).

Features that are not boolean are scanned from their sorted order as the exact fitter does.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from geql.trees._kernels import (
    NONFINITE_X,
    NONFINITE_Y,
    _leaf_values,
    _midpoint,
    mirror_empty_subtrees,
)

EPS = np.finfo(np.float64).eps
# Relative slack on a dismissal, far above the few roundings of a cross-multiplied comparison.
SLACK = 1e-9


@njit(cache=True)
def nonzero_lists(X, boolean):
    """CSR of the boolean features' ones: ``(indptr, indices)`` over the rows of ``X``.

    Row ``i``'s ones are ``indices[indptr[i]:indptr[i + 1]]``, in feature order (int32).
    """
    n, n_features = X.shape
    indptr = np.zeros(n + 1, np.int64)
    count = 0
    for i in range(n):
        for f in range(n_features):
            if boolean[f] and X[i, f] != 0.0:
                count += 1
        indptr[i + 1] = count
    indices = np.empty(count, np.int32)
    k = 0
    for i in range(n):
        for f in range(n_features):
            if boolean[f] and X[i, f] != 0.0:
                indices[k] = f
                k += 1
    return indptr, indices


@njit(cache=True)
def _dismissed(sl, sr, wl, wr, l2, e, best_num, best_den):
    """Whether the exact fitter's comparison must reject a candidate known to within ``e``.

    ``sl``, ``sr`` approximate the candidate's left and right sums (each within ``e`` of the
    exact fitter's); its denominator is computed exactly as the fitter computes it.
    """
    if best_num < 0.0:
        return False  # no best yet: the first candidate is always taken
    a = wr + l2
    b = wl + l2
    upper_l = abs(sl) + e
    upper_r = abs(sr) + e
    num = sl * sl * a + sr * sr * b
    err = (2.0 * abs(sl) + e) * e * a + (2.0 * abs(sr) + e) * e * b
    err += 8.0 * EPS * (upper_l * upper_l * a + upper_r * upper_r * b)
    den = (wl + l2) * (wr + l2)
    return (num + err) * best_den * (1.0 + SLACK) < best_num * den * (1.0 - SLACK)


@njit(cache=True)
def _zeros_sum(X, members, f, r, side, c):
    """The residuals of the rows (of side ``c``, or all if ``c < 0``) where ``x_f`` is 0.

    Summed in row order, as the exact fitter's scan of feature ``f``'s stable order sums them.
    """
    s = 0.0
    for i in range(members.shape[0]):
        if (c < 0 or side[i] == c) and X[members[i], f] == 0.0:
            s += r[i]
    return s


@njit(cache=True)
def fit_depth2_sparse(
    X, members, y, boolean, indptr, indices, dense, dense_order, order0,
    l2, scale, feature_out, threshold_out, leaf_out, pred_out,
):  # fmt: skip
    """A depth-2 tree fit to ``y[i]`` at rows ``members[i]`` of ``X``, as the exact fitter fits it.

    ``boolean[f]``: feature ``f`` is 0 or 1 at every row; ``indptr, indices``: the CSR of the
    ones (:func:`nonzero_lists`, rows of ``X``); ``dense``: the other features, in order, and
    ``dense_order[k]`` the stable order of ``members``' positions by feature ``dense[k]``;
    ``order0``: that order for feature 0 (whatever its kind). Unit weights, every feature
    searched, ``fit_depth = 2``. Writes the tree (leaves times ``scale``) and the unscaled fit
    into ``pred_out`` (if not empty); returns the SSE or ``NONFINITE_X`` / ``NONFINITE_Y``.
    """
    m = members.shape[0]
    n_features = X.shape[1]
    for i in range(m):
        if not np.isfinite(y[i]):
            return NONFINITE_Y
    for k in range(dense.shape[0]):
        f = dense[k]
        for i in range(m):
            if not np.isfinite(X[members[i], f]):
                return NONFINITE_X
    slot_of = np.full(n_features, -1, np.int64)  # a dense feature's row of dense_order
    for k in range(dense.shape[0]):
        slot_of[dense[k]] = k
    u = EPS / 2.0
    split = np.zeros(3, np.bool_)
    side = np.zeros(m, np.uint8)
    f0 = -1
    lo0 = 0.0
    hi0 = 0.0
    r = np.empty(m)
    # The root, as _fit_depth2 (and _best_split) search it.
    w_node = 0.0
    sy = 0.0
    lo = np.inf
    hi = -np.inf
    for i in range(m):
        v = y[order0[i]]
        w_node += 1.0
        sy += v
        lo = min(lo, v)
        hi = max(hi, v)
    if m >= 2 and hi > lo:
        mean = sy / w_node
        abs_total = 0.0
        for i in range(m):
            r[i] = y[i] - mean
            abs_total += abs(r[i])
        s_total = 0.0
        for i in range(m):
            s_total += r[order0[i]]
        ones_sum = np.zeros(n_features)
        ones_count = np.zeros(n_features, np.int64)
        for i in range(m):
            row = members[i]
            for k in range(indptr[row], indptr[row + 1]):
                ones_sum[indices[k]] += r[i]
                ones_count[indices[k]] += 1
        e = 8.0 * (m + 2) * u * abs_total
        best_num = -1.0
        best_den = 1.0
        for f in range(n_features):
            if boolean[f]:
                k1 = ones_count[f]
                if k1 == 0 or k1 == m:
                    continue  # constant
                w_left = float(m - k1)
                w_right = w_node - w_left
                sr = ones_sum[f]
                sl = s_total - sr
                if _dismissed(sl, sr, w_left, w_right, l2, e, best_num, best_den):
                    continue
                s_left = _zeros_sum(X, members, f, r, side, -1)
                s_right = s_total - s_left
                num = s_left * s_left * (w_right + l2) + s_right * s_right * (w_left + l2)
                den = (w_left + l2) * (w_right + l2)
                if num * best_den > best_num * den:
                    best_num = num
                    best_den = den
                    f0 = f
                    lo0 = 0.0
                    hi0 = 1.0
                continue
            order = dense_order[slot_of[f]]
            if X[members[order[0]], f] == X[members[order[m - 1]], f]:
                continue
            w_left = 0.0
            s_left = 0.0
            s = order[0]
            value = X[members[s], f]
            for i in range(m - 1):
                w_left += 1.0
                s_left += r[s]
                s = order[i + 1]
                next_value = X[members[s], f]
                if next_value <= value:
                    continue
                previous = value
                value = next_value
                w_right = w_node - w_left
                if w_left <= 0.0 or w_right <= 0.0:
                    continue
                s_right = s_total - s_left
                num = s_left * s_left * (w_right + l2) + s_right * s_right * (w_left + l2)
                den = (w_left + l2) * (w_right + l2)
                if num * best_den > best_num * den:
                    best_num = num
                    best_den = den
                    f0 = f
                    lo0 = previous
                    hi0 = next_value
    leaf = np.zeros(m, np.uint8)
    best_f = np.full(2, -1, np.int64)
    best_lo = np.zeros(2)
    best_hi = np.zeros(2)
    if f0 >= 0:
        split[0] = True
        feature_out[0] = f0
        threshold_out[0] = _midpoint(lo0, hi0)
        for i in range(m):
            side[i] = X[members[i], f0] > lo0
        _children(X, members, y, r, side, boolean, indptr, indices, slot_of, dense_order,
                  order0, l2, best_f, best_lo, best_hi)  # fmt: skip
        for c in range(2):
            node = 1 + c
            if best_f[c] >= 0:
                split[node] = True
                feature_out[node] = best_f[c]
                threshold_out[node] = _midpoint(best_lo[c], best_hi[c])
            else:
                feature_out[node] = 0
                threshold_out[node] = np.inf
        for i in range(m):
            c = side[i]
            j = 2 * c
            if split[1 + c]:
                j += X[members[i], best_f[c]] > best_lo[c]
            leaf[i] = j
    else:
        for node in range(3):
            feature_out[node] = 0
            threshold_out[node] = np.inf
    counts = np.zeros(4, np.int64)
    for i in range(m):
        counts[leaf[i]] += 1
    fill = np.zeros(4, np.int64)
    for j in range(1, 4):
        fill[j] = fill[j - 1] + counts[j - 1]
    starts = fill.copy()
    bucket = np.empty(m, np.int64)
    for i in range(m):
        s = order0[i]
        j = leaf[s]
        bucket[fill[j]] = s
        fill[j] += 1
    sse = _leaf_values(y, np.empty(0), True, bucket, starts, fill, l2, leaf_out)
    mirror_empty_subtrees(split, feature_out, threshold_out, leaf_out)
    if pred_out.shape[0] > 0:
        for i in range(m):
            pred_out[i] = leaf_out[leaf[i]]
    for j in range(4):
        leaf_out[j] *= scale
    return sse


@njit(cache=True)
def _children(
    X, members, y, r, side, boolean, indptr, indices, slot_of, dense_order, order0, l2,
    best_f, best_lo, best_hi,
):  # fmt: skip
    """Both children's best splits (``best_f[c]`` between ``best_lo[c]`` and ``best_hi[c]``).

    As _fit_depth2 finds them: each side's candidates in feature order, then in value order.
    """
    m = members.shape[0]
    n_features = X.shape[1]
    u = EPS / 2.0
    cw = np.zeros(2)
    cy = np.zeros(2)
    clo = np.full(2, np.inf)
    chi = np.full(2, -np.inf)
    for i in range(m):
        s = order0[i]
        c = side[s]
        v = y[s]
        cw[c] += 1.0
        cy[c] += v
        clo[c] = min(clo[c], v)
        chi[c] = max(chi[c], v)
    search = np.zeros(2, np.bool_)
    cmean = np.zeros(2)
    for c in range(2):
        search[c] = cw[c] >= 2.0 and chi[c] > clo[c]
        if search[c]:
            cmean[c] = cy[c] / cw[c]
    abs_total = 0.0
    for i in range(m):
        r[i] = y[i] - cmean[side[i]]
        abs_total += abs(r[i])
    cr = np.zeros(2)
    for i in range(m):
        s = order0[i]
        cr[side[s]] += r[s]
    if not (search[0] or search[1]):
        return
    ones_sum = np.zeros((2, n_features))
    ones_count = np.zeros((2, n_features), np.int64)
    for i in range(m):
        row = members[i]
        c = side[i]
        for k in range(indptr[row], indptr[row + 1]):
            ones_sum[c, indices[k]] += r[i]
            ones_count[c, indices[k]] += 1
    e = 8.0 * (m + 2) * u * abs_total
    best_num = np.full(2, -1.0)
    best_den = np.ones(2)
    w_left = np.zeros(2)
    s_left = np.zeros(2)
    last = np.zeros(2)
    for f in range(n_features):
        if boolean[f]:
            for c in range(2):
                k1 = ones_count[c, f]
                if not search[c] or k1 == 0 or float(k1) == cw[c]:
                    continue  # one side of the candidate would be empty: never a candidate
                wl = cw[c] - k1
                wr = cw[c] - wl
                sr = ones_sum[c, f]
                sl = cr[c] - sr
                if _dismissed(sl, sr, wl, wr, l2, e, best_num[c], best_den[c]):
                    continue
                sl = _zeros_sum(X, members, f, r, side, c)
                sr = cr[c] - sl
                num = sl * sl * (wr + l2) + sr * sr * (wl + l2)
                den = (wl + l2) * (wr + l2)
                if num * best_den[c] > best_num[c] * den:
                    best_num[c] = num
                    best_den[c] = den
                    best_f[c] = f
                    best_lo[c] = 0.0
                    best_hi[c] = 1.0
            continue
        order = dense_order[slot_of[f]]
        for c in range(2):
            w_left[c] = 0.0
            s_left[c] = 0.0
        for i in range(m):
            s = order[i]
            c = side[s]
            v = X[members[s], f]
            wl = w_left[c]
            if wl > 0.0 and v > last[c] and search[c]:
                sl = s_left[c]
                wr = cw[c] - wl
                sr = cr[c] - sl
                num = sl * sl * (wr + l2) + sr * sr * (wl + l2)
                den = (wl + l2) * (wr + l2)
                if num * best_den[c] > best_num[c] * den:
                    best_num[c] = num
                    best_den[c] = den
                    best_f[c] = f
                    best_lo[c] = last[c]
                    best_hi[c] = v
            last[c] = v
            w_left[c] = wl + 1.0
            s_left[c] += r[s]


@njit(cache=True)
def boolean_order(X, members, f):
    """The stable order of ``members``' positions by boolean feature ``f``: zeros, then ones."""
    m = members.shape[0]
    out = np.empty(m, np.int64)
    k = 0
    for i in range(m):
        if X[members[i], f] == 0.0:
            out[k] = i
            k += 1
    for i in range(m):
        if X[members[i], f] != 0.0:
            out[k] = i
            k += 1
    return out


def boolean_features(X: np.ndarray) -> np.ndarray:
    """Which columns of ``X`` hold only 0 and 1 (``-0.0`` is 0)."""
    return ((X == 0.0) | (X == 1.0)).all(axis=0)


class SparseRows:
    """Rows' ones on their boolean features, as :meth:`TreeEnsemble.fit_tree_sparse` reads them.

    ``boolean`` marks the features that are 0 or 1 at every row, ``dense`` lists the others;
    row ``i``'s ones are ``indices[indptr[i]:indptr[i + 1]]``.
    """

    def __init__(self, boolean: np.ndarray, indptr: np.ndarray, indices: np.ndarray) -> None:
        self.boolean = np.ascontiguousarray(boolean, dtype=np.bool_)
        self.dense = np.flatnonzero(~self.boolean).astype(np.int64)
        self.indptr = indptr
        self.indices = indices

    @classmethod
    def of(cls, X: np.ndarray, boolean: np.ndarray | None = None) -> SparseRows:
        """The rows of ``X`` (C-contiguous float64), with ``boolean`` (default: detected)."""
        if boolean is None:
            boolean = boolean_features(X)
        boolean = np.ascontiguousarray(boolean, dtype=np.bool_)
        indptr, indices = nonzero_lists(X, boolean)
        return cls(boolean, indptr, indices)

    def __len__(self) -> int:
        return len(self.indptr) - 1

    def slid(self, dropped: int, fresh: SparseRows) -> SparseRows:
        """These rows without the first ``dropped``, then ``fresh``'s (same boolean features)."""
        start = self.indptr[dropped]
        indptr = np.concatenate(
            [self.indptr[dropped:] - start, fresh.indptr[1:] + (self.indptr[-1] - start)]
        )
        indices = np.concatenate([self.indices[start:], fresh.indices])
        return SparseRows(self.boolean, indptr, indices)
