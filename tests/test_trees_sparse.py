"""The sparse depth-2 fitter (boolean features from their ones) equals the exact one bit for bit.

``TreeEnsemble.fit_tree_sparse`` dismisses candidates from sums rounded differently from the
exact fitter's, under a bound on the rounding; these tests compare the trees, leaves, training
fits and SSEs with ``fit_tree`` on the same rows, on data made to have near ties and exact ties
(duplicated columns), on mixed data, on real MinAtar frames, and through the booster.
"""

from __future__ import annotations

import numpy as np
import pytest

from geql.approximators.booster import BoostedQ
from geql.approximators.booster.rows import FitRows
from geql.transitions import Transitions
from geql.trees import SparseRows, TreeEnsemble, boolean_features, presort


def fit_both(X: np.ndarray, members: np.ndarray, y: np.ndarray, l2: float):
    """(tree, fit, sse) of the exact fitter on ``X[members]`` and of the sparse one on ``X``."""
    Xm = np.ascontiguousarray(X[members])
    exact = TreeEnsemble(X.shape[1], 1, 2)
    fit_exact = np.empty(len(members))
    sse_exact = exact.fit_tree(
        Xm, y, weight=0.3, presorted=presort(Xm), pred=fit_exact, l2_regularization=l2
    )
    rows = SparseRows.of(X)
    dense_order = presort(np.ascontiguousarray(Xm[:, rows.dense]))
    sparse = TreeEnsemble(X.shape[1], 1, 2)
    fit_sparse = np.empty(len(members))
    sse_sparse = sparse.fit_tree_sparse(
        X, members, y, rows, dense_order, weight=0.3, pred=fit_sparse, l2_regularization=l2
    )
    return (exact.tree(0), fit_exact, sse_exact), (sparse.tree(0), fit_sparse, sse_sparse)


def assert_same(a, b) -> None:
    (tree_a, fit_a, sse_a), (tree_b, fit_b, sse_b) = a, b
    for part_a, part_b in zip(tree_a[:3], tree_b[:3], strict=True):
        np.testing.assert_array_equal(part_a, part_b)
    assert np.array_equal(fit_a, fit_b) and sse_a == sse_b


def random_case(rng: np.random.Generator, mixed: bool):
    n = int(rng.integers(1, 300))
    n_features = int(rng.integers(1, 25))
    X = (rng.random((n, n_features)) < rng.random(n_features) * 0.3).astype(float)
    if n_features > 2 and rng.random() < 0.4:  # exact ties: duplicated columns
        X[:, n_features // 2 :] = X[:, : n_features - n_features // 2]
    if mixed:
        k = int(rng.integers(1, n_features + 1))
        columns = rng.choice(n_features, k, replace=False)
        X[:, columns] = rng.integers(0, 4, (n, k)) * rng.choice([0.5, 1.0, -1.0])
        if rng.random() < 0.5:
            X[:, columns[0]] = rng.normal(size=n)
    # Integer targets make many exactly tied gains; normal ones many near ties.
    y = rng.normal(size=n) if rng.random() < 0.6 else rng.integers(0, 3, n).astype(float)
    members = np.sort(rng.choice(n, int(rng.integers(1, n + 1)), replace=False))
    return X, members, np.ascontiguousarray(y[members])


@pytest.mark.parametrize("mixed", [False, True])
@pytest.mark.parametrize("l2", [0.0, 10.0])
def test_sparse_fit_equals_the_exact_fit_on_random_data(mixed: bool, l2: float) -> None:
    rng = np.random.default_rng(37 + mixed + int(l2))
    for _ in range(150):
        X, members, y = random_case(rng, mixed)
        assert_same(*fit_both(X, members, y, l2))


def test_boolean_features_and_sparse_rows() -> None:
    X = np.array([[0.0, 1.0, 0.5], [-0.0, 0.0, 0.0], [1.0, 1.0, 2.0]])
    np.testing.assert_array_equal(boolean_features(X), [True, True, False])
    rows = SparseRows.of(X)
    np.testing.assert_array_equal(rows.dense, [2])
    np.testing.assert_array_equal(rows.indptr, [0, 1, 1, 3])
    np.testing.assert_array_equal(rows.indices, [1, 0, 1])
    slid = rows.slid(1, SparseRows.of(X[:1], rows.boolean))
    np.testing.assert_array_equal(slid.indptr, [0, 0, 2, 3])
    np.testing.assert_array_equal(slid.indices, [0, 1, 1])


def minatar_frames(game: str, n: int, seed: int) -> np.ndarray:
    """``n`` flattened frames of random play in MinAtar's ``game``."""
    environment = pytest.importorskip("minatar").Environment
    env = environment(game)
    env.seed(seed)
    rng = np.random.default_rng(seed)
    frames = []
    env.reset()
    while len(frames) < n:
        frames.append(env.state().reshape(-1).astype(np.float64))
        _, done = env.act(int(rng.integers(env.num_actions())))
        if done:
            env.reset()
    return np.array(frames)


@pytest.mark.parametrize("game", ["breakout", "space_invaders", "seaquest"])
def test_sparse_fit_equals_the_exact_fit_on_minatar_frames(game: str) -> None:
    X = minatar_frames(game, 400, seed=1)
    assert boolean_features(X).all()
    rng = np.random.default_rng(2)
    for trial in range(12):
        members = np.sort(rng.choice(len(X), int(rng.integers(50, len(X) + 1)), replace=False))
        pixels = rng.choice(X.shape[1], 3, replace=False)
        y = X[members][:, pixels] @ rng.normal(size=3) + 0.1 * rng.normal(size=len(members))
        if trial % 3 == 0:
            y = np.round(y)  # exact ties between pixels that move together
        assert_same(*fit_both(X, members, np.ascontiguousarray(y), 10.0 * (trial % 2)))


def booster_run(sparse: bool, batches: list[Transitions]) -> dict[str, np.ndarray]:
    FitRows.sparse_booleans = sparse
    try:
        q = BoostedQ.build(
            3, batches[0].X.shape[1], gamma=0.99, seed=5, action_encoding="shared",
            min_transitions=600, steps_per_tree=35, target_every=4, l2_regularization=10.0,
            max_trees=60,
        )  # fmt: skip
        for t, batch in enumerate(batches):
            q.update(batch, t)
        return q.to_arrays()
    finally:
        FitRows.sparse_booleans = True


def test_the_booster_learns_the_same_model_with_sparse_booleans() -> None:
    """Through the window's slides, a distillation, and a feature that stops being boolean."""
    X = minatar_frames("breakout", 1600, seed=3)[:, :120]
    rng = np.random.default_rng(4)
    X[:, 7] = rng.integers(0, 3, len(X)) / 2.0 * (np.arange(len(X)) >= 1000)  # 0/1 until row 1000
    X[:, 11] = rng.normal(size=len(X))  # never boolean
    batches, start = [], 0
    while start < len(X) - 1:
        end = min(start + int(rng.integers(5, 60)), len(X) - 1)
        rows = np.arange(start, end)
        batches.append(
            Transitions(
                X=X[rows],
                A=rng.integers(0, 3, len(rows)),
                R=X[rows + 1, :4].sum(1),
                X2=X[rows + 1],
                terminated=np.arange(len(rows)) == len(rows) - 1,
            )  # fmt: skip
        )
        start = end
    sparse, dense = booster_run(True, batches), booster_run(False, batches)
    assert sparse.keys() == dense.keys()
    for key in sparse:
        np.testing.assert_array_equal(sparse[key], dense[key], err_msg=key)
