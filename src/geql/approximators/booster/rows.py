"""Which rows each of a round's trees is fit to, and the sorts or bins its split search reads.

Exact splits read each column's stable sort of the rows (:func:`geql.trees.presort`). The
buffer's sort is kept up to date as episodes come and go (:func:`geql.trees.slide_presort`) and
each action's sort is read off it (:func:`geql.trees.split_presort`), so no round sorts the
buffer again. Histogram splits (``max_bins``) read the rows' bin codes instead.

Features that are 0 or 1 at every row seen (MinAtar's frames, one-hot codes) are read from
their ones instead (:class:`geql.trees.SparseRows`, kept up to date as the window slides): only
the other features are sorted, and the trees are the same to the last bit
(:meth:`geql.trees.TreeEnsemble.fit_tree_sparse`).
"""

from __future__ import annotations

import numpy as np

from geql.transitions import Transitions
from geql.trees import (
    FeatureBins,
    SparseRows,
    boolean_features,
    presort,
    slide_presort,
    split_presort,
)

# (output, buffer rows, their features, their presort): output -1 is the shared tree (every
# row, added to every action); with histogram splits the features and the presort are None.
Group = tuple[int, np.ndarray, np.ndarray | None, np.ndarray | None]


class FitRows:
    """The fitting side of the buffer: its presort (exact splits) or its bins (histograms).

    With exact depth-2 trees over every row, boolean features are read from their ones
    (``sparse``) and ``order`` sorts the other features only; ``sparse_booleans = False`` (a
    class switch for benchmarks) sorts every feature, as before.
    """

    sparse_booleans = True

    def __init__(
        self, n_actions: int, action_encoding: str, max_bins: int, max_depth: int = 2
    ) -> None:
        self.n_actions = n_actions
        self.action_encoding = action_encoding
        self.max_bins = max_bins
        self.eye = np.eye(n_actions)
        self.bins: FeatureBins | None = None
        self.order: np.ndarray | None = None  # the buffer's presort (exact splits)
        self._binned_at = 0  # transitions seen when the cuts were last placed
        self._seen = 0  # transitions seen
        # Whether each feature has been 0 or 1 at every row so far (None: no row yet, or not
        # applicable); the sparse rows of the buffer while some feature is.
        self._may_be_sparse = (
            self.sparse_booleans and not max_bins and max_depth == 2
            and action_encoding != "feature"
        )  # fmt: skip
        self.boolean: np.ndarray | None = None
        self.sparse: SparseRows | None = None

    def forget(self) -> None:
        """Drop the sort and the cuts (a loaded model's buffer starts empty)."""
        self.bins = None
        self.order = None
        self.sparse = None

    def split_features(self, data: Transitions) -> np.ndarray:
        """The features a tree splits on: ``x``, or ``[x, onehot(a)]`` for ``"feature"``."""
        if self.action_encoding == "feature":
            return np.hstack([data.X, self.eye[data.A]])
        return data.X

    def codes(self, batch: Transitions) -> np.ndarray | None:
        """``batch``'s bin codes under the current cuts (None before any, or without bins)."""
        return None if self.bins is None else self.bins.codes(self.split_features(batch))

    def slide(self, data: Transitions, batch: Transitions, kept: int) -> np.ndarray | None:
        """Follow the buffer ``data``: ``batch`` joined its last ``kept`` rows.

        Returns the whole buffer's codes when the cuts were placed again, else None.
        """
        if self._may_be_sparse and self._slide_sparse(data, batch, kept):
            pass
        elif not self.max_bins and self.action_encoding != "feature":
            self._slide_order(data, batch, kept)
        self._seen += len(batch)
        since = self._seen - self._binned_at
        if self.max_bins and (self.bins is None or since >= min(self._binned_at, len(data))):
            return self._place_cuts(data)
        return None

    def _slide_sparse(self, data: Transitions, batch: Transitions, kept: int) -> bool:
        """Follow the buffer with boolean features sparse; False once no feature is boolean.

        A feature leaves the boolean set for good at its first other value: the buffer's sparse
        rows and the other features' sort are then made again from the whole buffer.
        """
        fresh = boolean_features(batch.X)
        boolean = fresh if self.boolean is None else self.boolean & fresh
        if not boolean.any():
            if self.sparse is not None:  # the sorts of every feature, from scratch
                self.sparse = self.order = None
            self.boolean = boolean
            self._may_be_sparse = False
            return False
        X = np.ascontiguousarray(data.X)
        if self.sparse is None or kept == 0 or not np.array_equal(boolean, self.boolean):
            self.boolean = boolean
            self.sparse = SparseRows.of(X, boolean)
            self.order = presort(np.ascontiguousarray(X[:, self.sparse.dense]))
            return True
        new = SparseRows.of(np.ascontiguousarray(batch.X), boolean)
        dropped = len(self.sparse) - kept
        self.sparse = self.sparse.slid(dropped, new)
        dense = self.sparse.dense
        if len(dense):
            fresh_order = presort(np.ascontiguousarray(batch.X[:, dense])) + kept
            self.order = slide_presort(
                self.order, dropped, np.ascontiguousarray(X[:, dense]), fresh_order
            )
        else:
            self.order = np.empty((0, len(X)), np.int64)
        return True

    def _slide_order(self, data: Transitions, batch: Transitions, kept: int) -> None:
        """Keep ``order``, the stable sort of every column of the buffer, up to date.

        The rows that left the window are dropped from each column's order, the rest shift
        down, and the new episode's rows (sorted alone) are merged in after any equal value:
        what ``presort`` of the whole buffer gives (a stable sort: equal values in row order),
        bit for bit, without sorting the whole buffer after every episode.
        """
        X = data.X
        if self.order is None or kept == 0:
            self.order = presort(np.ascontiguousarray(X))
            return
        dropped = self.order.shape[1] - kept
        fresh = presort(np.ascontiguousarray(batch.X)) + kept
        self.order = slide_presort(self.order, dropped, np.ascontiguousarray(X), fresh)

    def _place_cuts(self, data: Transitions) -> np.ndarray:
        """Place the histogram cuts on the buffered rows; return every row's codes.

        Called when the transitions seen since the last placement reach the smaller of those
        seen before it and the buffer's size: the cuts follow the growing buffer closely early on
        and are re-placed once per turnover of the buffer later, so recoding stays a constant
        amount of work per transition.
        """
        X = self.split_features(data)
        self.bins = FeatureBins(X.shape[1], self.max_bins).fit(X)
        self._binned_at = self._seen
        return self.bins.codes(X)

    def groups(self, data: Transitions, rows: np.ndarray) -> list[Group]:
        """The trees a round fits on the buffer's ``rows`` (sorted, distinct), as groups.

        ``"feature"`` has one group over ``[x, onehot(a)]``, output 0; ``"shared"`` a shared group
        before the per-action ones.
        """
        every = len(rows) == len(data)  # rows are sorted and distinct: then they are all rows
        A = data.A if every else data.A[rows]
        if self.bins is not None:
            outputs = [0] if self.action_encoding == "feature" else []
            if self.action_encoding == "shared":
                outputs.append(-1)
            groups: list[Group] = [(output, rows, None, None) for output in outputs]
            if self.action_encoding != "feature":
                groups += [(int(a), rows[A == a], None, None) for a in np.unique(A)]
            return groups
        if self.sparse is not None and every:
            return self._sparse_groups(A)
        X_rows = data.X if every else data.X[rows]
        if self.order is not None and every:
            return self._groups_from_order(X_rows, A)
        if self.action_encoding == "feature":
            X_sa = np.ascontiguousarray(np.hstack([X_rows, self.eye[A]]))
            return [(0, rows, X_sa, presort(X_sa))]
        groups = []
        if self.action_encoding == "shared":
            X_rows = np.ascontiguousarray(X_rows)
            groups.append((-1, rows, X_rows, presort(X_rows)))
        for action in np.unique(A):
            mine = rows[A == action]
            X = np.ascontiguousarray(data.X[mine])
            groups.append((int(action), mine, X, presort(X)))
        return groups

    def _sparse_groups(self, A: np.ndarray) -> list[Group]:
        """``groups`` of the whole buffer with sparse booleans: features None, the dense sorts."""
        rows = np.arange(len(A))
        groups: list[Group] = []
        if self.action_encoding == "shared":
            groups.append((-1, rows, None, self.order))
        n_dense = len(self.sparse.dense)
        if n_dense:
            flat, counts = split_presort(self.order, A, self.n_actions)
        else:
            counts = np.bincount(A, minlength=self.n_actions)
        start = 0
        for action, count in enumerate(counts):
            if count:
                if n_dense:
                    sub = flat[start : start + n_dense * count].reshape(n_dense, count)
                else:
                    sub = np.empty((0, count), np.int64)
                groups.append((action, rows[A == action], None, sub))
            start += n_dense * count
        return groups

    def _groups_from_order(self, X: np.ndarray, A: np.ndarray) -> list[Group]:
        """``groups`` of the whole buffer, each group's sort read off the buffer's.

        Filtering a stable sort to one action's rows keeps it stable, so each group's order is
        ``presort`` of its rows exactly.
        """
        rows = np.arange(len(X))
        groups: list[Group] = []
        if self.action_encoding == "shared":
            groups.append((-1, rows, np.ascontiguousarray(X), self.order))
        flat, counts = split_presort(self.order, A, self.n_actions)
        start = 0
        for action, count in enumerate(counts):
            if count:
                mine = rows[A == action]
                sub = flat[start : start + X.shape[1] * count].reshape(X.shape[1], count)
                groups.append((action, mine, np.ascontiguousarray(X[mine]), sub))
            start += X.shape[1] * count
        return groups
