"""The numba kernels of ``TreeEnsemble``: exact greedy least-squares trees (CART) and prediction.

A tree of layout depth ``d`` has ``2**d - 1`` internal nodes (node ``i`` has children ``2i+1`` and
``2i+2``) and ``2**d`` leaves; a row goes right when ``x[feature] > threshold``. A node that does
not split gets ``threshold = +inf`` (every row goes left) and its right subtree is a copy of its
left subtree, so prediction never needs to know where the real tree ends.

The fitter sorts every feature once (or takes a presorted order, which boosting computes once for
all its trees) and then keeps, for every node and every feature, the node's samples sorted by that
feature in one contiguous segment; a split stably partitions the segments, so each level costs
``O(n_features * n)``. The best split of a node maximizes ``S_L**2/W_L + S_R**2/W_R`` over all
features and all midpoints between consecutive distinct values, as scikit-learn's best splitter
does; ``y`` is centred on the node mean first, which keeps the prefix sums accurate.

The booster's trees (depth 2, unit weights, every feature searched) take a path that partitions
nothing: both children's splits are searched in one pass over the root's order of each feature
(``_fit_depth2``). It gives the general path's trees bit for bit, with no partitioning
work (``benchmarks/bench_histogram.py`` times both paths).
"""

from __future__ import annotations

import numpy as np
from numba import njit

NONFINITE_X = -1.0
NONFINITE_Y = -2.0
NO_ROOT_SPLIT = -3.0


@njit(cache=True)
def _argsort_small(values: np.ndarray) -> np.ndarray:
    """Argsort; insertion sort for the tiny arrays GEQL fits on every episode."""
    n = values.shape[0]
    if n > 24:
        return np.argsort(values, kind="mergesort")
    order = np.empty(n, np.int64)
    for i in range(n):
        j = i
        v = values[i]
        while j > 0 and values[order[j - 1]] > v:
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    return order


@njit(cache=True)
def presort(X: np.ndarray) -> np.ndarray:
    """``(n_features, n)`` row indices sorting each column of ``X``; reusable across many fits."""
    n, n_features = X.shape
    order = np.empty((n_features, n), np.int64)
    column = np.empty(n)
    for f in range(n_features):
        for i in range(n):
            column[i] = X[i, f]
        order[f] = _argsort_small(column)
    return order


@njit(cache=True)
def _best_split(xt, w, r, order, start, end, feature_order, node, max_features, unit, l2):
    """The best ``(feature, position)`` of a node's segment, or ``(-1, -1)`` if none is valid.

    ``r`` holds ``w * (y - node mean)`` for the node's samples; ``unit``: every weight is 1 (not
    read, which spares a scattered load per sample; adding 1.0 is what reading it would add).
    The score is ``S_L**2/(W_L + l2) + S_R**2/(W_R + l2)`` over those centred sums: the
    L2-penalized gain of the children's departures from the node's mean (``l2 = 0``: plain
    least squares, the penalty adding exactly nothing).
    """
    n_features = xt.shape[0]
    w_total = 0.0
    s_total = 0.0
    for i in range(start, end):
        s = order[0, i]
        w_total += 1.0 if unit else w[s]
        s_total += r[s]
    # The best S_L**2/(W_L + l2) + S_R**2/(W_R + l2) is kept as a fraction best_num / best_den
    # and compared by cross-multiplying: two divisions per candidate would dominate the scan.
    best_num = -1.0
    best_den = 1.0
    best_feature = -1
    best_pos = -1
    visited = 0
    for k in range(n_features):
        f = feature_order[node, k] if feature_order.shape[0] > 0 else k
        if xt[f, order[f, start]] == xt[f, order[f, end - 1]]:
            continue  # a constant feature is not counted as drawn, as in scikit-learn
        if visited >= max_features:
            break
        visited += 1
        w_left = 0.0
        s_left = 0.0
        s = order[f, start]
        value = xt[f, s]
        for i in range(start, end - 1):
            w_left += 1.0 if unit else w[s]
            s_left += r[s]
            s = order[f, i + 1]
            next_value = xt[f, s]
            if next_value <= value:
                continue
            value = next_value
            w_right = w_total - w_left
            if w_left <= 0.0 or w_right <= 0.0:
                continue
            s_right = s_total - s_left
            num = s_left * s_left * (w_right + l2) + s_right * s_right * (w_left + l2)
            den = (w_left + l2) * (w_right + l2)
            if num * best_den > best_num * den:
                best_num = num
                best_den = den
                best_feature = f
                best_pos = i
    return best_feature, best_pos


@njit(cache=True)
def mirror_empty_subtrees(split, feature_out, threshold_out, leaf_out) -> None:
    """Make the empty subtree right of every node that does not split a copy of its left one."""
    n_internal = feature_out.shape[0]
    n_nodes = n_internal + leaf_out.shape[0]
    source = np.arange(n_nodes)
    for node in range(1, n_nodes):
        parent = (node - 1) // 2
        is_right = node == 2 * parent + 2
        if source[parent] != parent:
            source[node] = 2 * source[parent] + 1 + is_right
        elif is_right and not split[parent]:
            source[node] = node - 1
        src = source[node]
        if src != node:
            if node < n_internal:
                feature_out[node] = feature_out[src]
                threshold_out[node] = threshold_out[src]
            else:
                leaf_out[node - n_internal] = leaf_out[src - n_internal]


@njit(cache=True)
def _midpoint(lo: float, hi: float) -> float:
    """The threshold between consecutive distinct values ``lo < hi``: their midpoint.

    (Halving a subnormal can round: a midpoint outside [lo, hi) falls back to lo.)
    """
    threshold = lo / 2.0 + hi / 2.0
    if not lo <= threshold < hi:
        threshold = lo
    return threshold


@njit(cache=True)
def _leaf_values(y, w, unit, rows, starts, ends, l2, leaf_out) -> float:
    """Each leaf ``j`` from its rows ``rows[starts[j]:ends[j]]``: ``sum(w y) / (sum(w) + l2)``.

    An empty leaf is 0. Returns the weighted SSE, summed leaf by leaf, each leaf's rows in order.
    """
    sse = 0.0
    for j in range(leaf_out.shape[0]):
        start = starts[j]
        end = ends[j]
        if end == start:
            leaf_out[j] = 0.0
            continue
        w_leaf = 0.0
        sy = 0.0
        for i in range(start, end):
            s = rows[i]
            w_leaf += 1.0 if unit else w[s]
            sy += y[s] if unit else w[s] * y[s]
        mean = sy / (w_leaf + l2)
        for i in range(start, end):
            s = rows[i]
            sse += (y[s] - mean) ** 2 if unit else w[s] * (y[s] - mean) ** 2
        leaf_out[j] = mean
    return sse


@njit(cache=True)
def _fit_depth2(xt, y, order, l2, fit_depth, scale, feature_out, threshold_out, leaf_out, pred_out):
    """``fit_tree_kernel`` for a depth-2 layout, unit weights and every feature searched.

    The same tree, leaves (unscaled), training fit and SSE, bit for bit, without partitioning
    any feature's order: each child's split is searched in one pass over the parent's order of
    each feature, the row's side choosing whose sums it adds to (a child's order is the stable
    partition of its parent's, so its sums are added in the same order), and each child's and
    leaf's sums are taken over feature 0's order, as the general path takes them. Leaves are
    written times ``scale``. Returns the SSE, or ``NO_ROOT_SPLIT`` (nothing written) when the
    root does not split.
    """
    n_features, n = xt.shape
    if n < 2 or fit_depth < 1:
        return NO_ROOT_SPLIT
    w_node = 0.0
    sy = 0.0
    lo = np.inf
    hi = -np.inf
    for i in range(n):
        s = order[0, i]
        v = y[s]
        w_node += 1.0
        sy += v
        lo = min(lo, v)
        hi = max(hi, v)
    if not hi > lo:
        return NO_ROOT_SPLIT
    mean = sy / w_node
    r = np.empty(n)
    for i in range(n):
        r[i] = y[i] - mean
    f0, p0 = _best_split(
        xt, np.empty(0), r, order, 0, n, np.empty((0, 0), np.int64), 0, n_features, True, l2
    )
    if f0 < 0:
        return NO_ROOT_SPLIT
    lo0 = xt[f0, order[f0, p0]]
    hi0 = xt[f0, order[f0, p0 + 1]]
    t0 = _midpoint(lo0, hi0)
    side = np.empty(n, np.uint8)  # 0: a row of the left child, 1: of the right child
    row0 = xt[f0]
    for i in range(n):
        side[i] = row0[i] > lo0
    # Each child's sums over its rows in feature 0's order, as its segment there would give.
    cw = np.zeros(2)
    cy = np.zeros(2)
    clo = np.full(2, np.inf)
    chi = np.full(2, -np.inf)
    for i in range(n):
        s = order[0, i]
        c = side[s]
        v = y[s]
        cw[c] += 1.0
        cy[c] += v
        clo[c] = min(clo[c], v)
        chi[c] = max(chi[c], v)
    search = np.zeros(2, np.bool_)
    cmean = np.zeros(2)
    for c in range(2):
        search[c] = fit_depth >= 2 and cw[c] >= 2.0 and chi[c] > clo[c]
        if search[c]:
            cmean[c] = cy[c] / cw[c]
    for i in range(n):
        r[i] = y[i] - cmean[side[i]]
    cr = np.zeros(2)
    for i in range(n):
        s = order[0, i]
        cr[side[s]] += r[s]
    best_num = np.full(2, -1.0)
    best_den = np.ones(2)
    best_f = np.full(2, -1, np.int64)
    best_lo = np.zeros(2)
    best_hi = np.zeros(2)
    if search[0] or search[1]:
        w_left = np.zeros(2)
        s_left = np.zeros(2)
        last = np.zeros(2)
        for f in range(n_features):
            row = xt[f]
            for c in range(2):
                w_left[c] = 0.0
                s_left[c] = 0.0
            for i in range(n):
                s = order[f, i]
                c = side[s]
                v = row[s]
                wl = w_left[c]
                if wl > 0.0 and v > last[c]:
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
    split = np.zeros(3, np.bool_)
    split[0] = True
    feature_out[0] = f0
    threshold_out[0] = t0
    for c in range(2):
        node = 1 + c
        if search[c] and best_f[c] >= 0:
            split[node] = True
            feature_out[node] = best_f[c]
            threshold_out[node] = _midpoint(best_lo[c], best_hi[c])
        else:
            feature_out[node] = 0
            threshold_out[node] = np.inf
    leaf = np.empty(n, np.uint8)
    counts = np.zeros(4, np.int64)
    for i in range(n):
        c = side[i]
        j = 2 * c
        if split[1 + c]:
            j += xt[best_f[c], i] > best_lo[c]
        leaf[i] = j
        counts[j] += 1
    # Each leaf's rows in feature 0's order: its segment, as the general path sums it.
    fill = np.zeros(4, np.int64)
    for j in range(1, 4):
        fill[j] = fill[j - 1] + counts[j - 1]
    starts = fill.copy()
    bucket = np.empty(n, np.int64)
    for i in range(n):
        s = order[0, i]
        j = leaf[s]
        bucket[fill[j]] = s
        fill[j] += 1
    sse = _leaf_values(y, np.empty(0), True, bucket, starts, fill, l2, leaf_out)
    mirror_empty_subtrees(split, feature_out, threshold_out, leaf_out)
    if pred_out.shape[0] > 0:
        for i in range(n):
            pred_out[i] = leaf_out[leaf[i]]
    for j in range(4):
        leaf_out[j] *= scale
    return sse


@njit(cache=True)
def fit_tree_kernel(
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    presorted: np.ndarray,
    feature_order: np.ndarray,
    max_features: int,
    fit_depth: int,
    scale: float,
    features: np.ndarray,
    thresholds: np.ndarray,
    leaves: np.ndarray,
    slot: int,
    pred_out: np.ndarray,
    l2: float = 0.0,
) -> float:
    """Fit one tree to ``(X, y, w)`` and write it into row ``slot`` of the layout arrays.

    ``w`` may be empty (all ones); samples of weight 0 take no part in the fit. ``presorted`` is
    empty or ``presort(X)``. ``feature_order`` is empty (all features, in order) or one row per
    internal node giving the order in which features are drawn; at most ``max_features``
    non-constant ones are searched. Levels at or below ``fit_depth`` do not split. Leaves are
    written multiplied by ``scale``; ``pred_out`` (if not empty) receives the unscaled training
    predictions. ``l2`` penalizes the leaf values' squares: a leaf is ``sum(w y) / (sum(w) +
    l2)``, shrunk towards 0 the fewer its samples, and a split maximizes the penalized gain of
    its children's departures from the node's mean (``_best_split``; 0: plain least squares,
    the leaf a mean). Returns the weighted training SSE, or
    ``NONFINITE_X`` / ``NONFINITE_Y``.
    """
    feature_out = features[slot]
    threshold_out = thresholds[slot]
    leaf_out = leaves[slot]
    n, n_features = X.shape
    n_internal = feature_out.shape[0]
    n_leaves = leaf_out.shape[0]
    depth = 0
    while (1 << depth) < n_leaves:
        depth += 1
    xt = np.empty((n_features, n))
    for i in range(n):
        if not np.isfinite(y[i]):
            return NONFINITE_Y
        for f in range(n_features):
            v = X[i, f]
            if not np.isfinite(v):
                return NONFINITE_X
            xt[f, i] = v
    unit = w.shape[0] == 0
    if unit:
        w = np.ones(n)
    # Only samples of positive weight enter the segments.
    m = n
    if not unit:
        m = 0
        for i in range(n):
            if w[i] > 0.0:
                m += 1
    # A depth-2 tree of unit weights searching every feature (the booster's) has its own path.
    depth2 = unit and n_internal == 3 and feature_order.shape[0] == 0 and max_features >= n_features
    if depth2 and presorted.shape[0] > 0:
        sse = _fit_depth2(
            xt, y, presorted, l2, fit_depth, scale, feature_out, threshold_out, leaf_out, pred_out
        )
        if sse != NO_ROOT_SPLIT:
            return sse
    # Row numbers as int32 and the side of each row as one byte: the fit's working set is what
    # bounds its speed on a large buffer (it outgrows the L2 cache).
    order = np.empty((n_features, m), np.int32)
    if presorted.shape[0] > 0 and unit:
        order[:] = presorted
    elif presorted.shape[0] > 0:
        for f in range(n_features):
            j = 0
            for i in range(n):
                s = presorted[f, i]
                if w[s] > 0.0:
                    order[f, j] = s
                    j += 1
    else:
        members = np.empty(m, np.int64)
        j = 0
        for i in range(n):
            if w[i] > 0.0:
                members[j] = i
                j += 1
        column = np.empty(m)
        for f in range(n_features):
            for i in range(m):
                column[i] = xt[f, members[i]]
            sub = _argsort_small(column)
            for i in range(m):
                order[f, i] = members[sub[i]]

    if depth2 and presorted.shape[0] == 0:
        sse = _fit_depth2(
            xt, y, order, l2, fit_depth, scale, feature_out, threshold_out, leaf_out, pred_out
        )
        if sse != NO_ROOT_SPLIT:
            return sse
    n_nodes = n_internal + n_leaves
    seg_start = np.zeros(n_nodes, np.int64)
    seg_end = np.zeros(n_nodes, np.int64)
    split = np.zeros(n_internal, np.bool_)
    seg_end[0] = m
    left_buffer = np.empty(m + 1, np.int32)  # one spare slot for the branch-free partition
    right_buffer = np.empty(m + 1, np.int32)
    goes_left = np.zeros(n, np.uint8)
    r = np.empty(n)
    level = -1
    for node in range(n_internal):
        start = seg_start[node]
        end = seg_end[node]
        if node == (1 << (level + 1)) - 1:
            level += 1
        left = 2 * node + 1
        parent_split = node == 0 or split[(node - 1) // 2]
        feature = -1
        pos = -1
        if parent_split and level < fit_depth and end - start >= 2:
            w_node = 0.0
            sy = 0.0
            lo = np.inf
            hi = -np.inf
            for i in range(start, end):
                s = order[0, i]
                w_node += 1.0 if unit else w[s]
                sy += y[s] if unit else w[s] * y[s]
                lo = min(lo, y[s])
                hi = max(hi, y[s])
            if hi > lo:
                mean = sy / w_node
                for i in range(start, end):
                    s = order[0, i]
                    r[s] = (y[s] - mean) if unit else w[s] * (y[s] - mean)
                feature, pos = _best_split(
                    xt, w, r, order, start, end, feature_order, node, max_features, unit, l2
                )
        if feature < 0:
            feature_out[node] = 0
            threshold_out[node] = np.inf
            seg_start[left] = start
            seg_end[left] = end
            seg_start[left + 1] = end
            seg_end[left + 1] = end
            continue
        lo_value = xt[feature, order[feature, pos]]
        hi_value = xt[feature, order[feature, pos + 1]]
        threshold = _midpoint(lo_value, hi_value)
        split[node] = True
        feature_out[node] = feature
        threshold_out[node] = threshold
        n_left = pos + 1 - start
        # The split feature's order already splits at pos: the rows before it go left.
        for i in range(start, end):
            goes_left[order[feature, i]] = i <= pos
        # Children that will not split need only one feature's order, for their leaf values.
        children_split = level + 1 < min(fit_depth, depth)
        for f in range(n_features if children_split else 1):
            if f == feature:
                continue  # already partitioned
            a = start
            b = start + n_left
            for i in range(start, end):
                # Write to both sides and advance one: no branch to mispredict.
                s = order[f, i]
                left_side = np.int64(goes_left[s])
                left_buffer[a] = s
                right_buffer[b] = s
                a += left_side
                b += 1 - left_side
            for i in range(start, start + n_left):
                order[f, i] = left_buffer[i]
            for i in range(start + n_left, end):
                order[f, i] = right_buffer[i]
        seg_start[left] = start
        seg_end[left] = start + n_left
        seg_start[left + 1] = start + n_left
        seg_end[left + 1] = end

    sse = _leaf_values(
        y, w, unit, order[0], seg_start[n_internal:], seg_end[n_internal:], l2, leaf_out
    )
    mirror_empty_subtrees(split, feature_out, threshold_out, leaf_out)

    for i in range(pred_out.shape[0]):
        node = 0
        for _ in range(depth):
            node = 2 * node + 1 + (X[i, feature_out[node]] > threshold_out[node])
        pred_out[i] = leaf_out[node - n_internal]
    for j in range(n_leaves):
        leaf_out[j] *= scale
    return sse


@njit(cache=True)
def slide_presort(order, dropped, X, fresh):
    """``presort(X)`` from the presort ``order`` of rows that began ``dropped`` rows earlier.

    ``order`` sorts rows ``0..``, of which the first ``dropped`` have left and the rest are the
    first rows of ``X``; ``fresh`` sorts the rows after them (numbered as rows of ``X``). Each
    column keeps the rows that stay, in order, and inserts each fresh row after every kept row
    of equal value (found by binary search): a stable sort of ``X`` for O(n) per column, plus
    O(log n) per fresh row, instead of a sort of all rows.
    """
    n_features, n = X.shape[1], X.shape[0]
    out = np.empty((n_features, n), np.int64)
    kept = np.empty(order.shape[1], np.int64)
    for f in range(n_features):
        n_kept = 0
        for i in range(order.shape[1]):
            s = order[f, i]
            kept[n_kept] = s - dropped
            n_kept += s >= dropped
        at = 0  # kept rows placed so far
        k = 0
        for j in range(fresh.shape[1]):
            value = X[fresh[f, j], f]
            lo, hi = at, n_kept
            while lo < hi:
                mid = (lo + hi) // 2
                if X[kept[mid], f] <= value:
                    lo = mid + 1
                else:
                    hi = mid
            for i in range(at, lo):
                out[f, k] = kept[i]
                k += 1
            out[f, k] = fresh[f, j]
            k += 1
            at = lo
        for i in range(at, n_kept):
            out[f, k] = kept[i]
            k += 1
    return out


@njit(cache=True)
def split_presort(order, group, n_groups):
    """The presort of each group's rows, read off ``order``, the presort of all rows.

    Row ``i`` belongs to group ``group[i]``; group ``g``'s ``(n_features, count_g)`` presort
    (its rows numbered within the group, in row order) is ``flat[n_features * start_g:]`` for
    ``start_g = counts[:g].sum()``. Filtering a stable sort keeps it stable, so each is exactly
    ``presort`` of the group's rows.
    """
    n_features, n = order.shape
    counts = np.zeros(n_groups, np.int64)
    position = np.empty(n, np.int64)
    for i in range(n):
        g = group[i]
        position[i] = counts[g]
        counts[g] += 1
    starts = np.zeros(n_groups, np.int64)
    for g in range(1, n_groups):
        starts[g] = starts[g - 1] + counts[g - 1]
    flat = np.empty(n_features * n, np.int64)
    fill = np.empty(n_groups, np.int64)
    for f in range(n_features):
        for g in range(n_groups):
            fill[g] = n_features * starts[g] + f * counts[g]
        for i in range(n):
            s = order[f, i]
            g = group[s]
            flat[fill[g]] = position[s]
            fill[g] += 1
    return flat, counts


@njit(cache=True)
def predict_rows(X, feature, threshold, leaf, output, n_trees, depth, bias, out, snap, snap_out):
    """Write ``bias + sum of trees`` for every row of ``X`` into ``out`` (n, n_outputs).

    Trees outer, rows inner: a tree's few numbers stay in registers across all rows. Each row
    still sums its trees in tree order, so the result equals ``predict_one`` bit for bit. If
    ``0 <= snap <= n_trees``, ``snap_out`` receives the sum of the first ``snap`` trees on the way
    (what ``n_trees=snap`` would give, to the last bit).
    """
    n_internal = (1 << depth) - 1
    for i in range(X.shape[0]):
        for o in range(out.shape[1]):
            out[i, o] = bias[o]
    for t in range(n_trees + 1):
        if t == snap:
            snap_out[:] = out
        if t == n_trees:
            break
        o = output[t]
        if depth == 2:
            # All three comparisons without branches: random rows would mispredict them.
            f0, f1, f2 = feature[t, 0], feature[t, 1], feature[t, 2]
            t0, t1, t2 = threshold[t, 0], threshold[t, 1], threshold[t, 2]
            for i in range(X.shape[0]):
                right = X[i, f0] > t0
                j = 2 * right + (right & (X[i, f2] > t2)) + ((1 - right) & (X[i, f1] > t1))
                out[i, o] += leaf[t, j]
        else:
            for i in range(X.shape[0]):
                node = 0
                for _ in range(depth):
                    node = 2 * node + 1 + (X[i, feature[t, node]] > threshold[t, node])
                out[i, o] += leaf[t, node - n_internal]


@njit(cache=True)
def predict_one(x, feature, threshold, leaf, output, n_trees, depth, bias):
    """``bias + sum of trees`` for one row ``x``, as a new (n_outputs,) array."""
    out = bias.copy()
    n_internal = (1 << depth) - 1
    if depth == 2:
        for t in range(n_trees):
            right = x[feature[t, 0]] > threshold[t, 0]
            left_down = x[feature[t, 1]] > threshold[t, 1]
            right_down = x[feature[t, 2]] > threshold[t, 2]
            j = 2 * right + (right & right_down) + ((1 - right) & left_down)
            out[output[t]] += leaf[t, j]
        return out
    for t in range(n_trees):
        node = 0
        for _ in range(depth):
            node = 2 * node + 1 + (x[feature[t, node]] > threshold[t, node])
        out[output[t]] += leaf[t, node - n_internal]
    return out
