"""TreeEnsemble: the fitter against scikit-learn, prediction, persistence, batch ensembles."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.ensemble import GradientBoostingRegressor, RandomForestRegressor
from sklearn.tree import DecisionTreeRegressor

from geql.errors import ConfigError, CorruptFileError
from geql.trees import TreeEnsemble, gradient_boosting, random_forest
from geql.trees import _kernels as tree_fit
from geql.trees._histogram import FeatureBins


def leaf_indices(ensemble: TreeEnsemble, index: int, X: np.ndarray) -> np.ndarray:
    """The leaf each row reaches in tree ``index``, walked in plain Python."""
    feature, threshold, _, _ = ensemble.tree(index)
    leaves = []
    for row in X:
        node = 0
        for _ in range(ensemble.max_depth):
            node = 2 * node + 1 + int(row[feature[node]] > threshold[node])
        leaves.append(node - len(feature))
    return np.array(leaves)


def python_predict(ensemble: TreeEnsemble, X: np.ndarray) -> np.ndarray:
    out = np.tile(ensemble.bias, (len(X), 1))
    for t in range(ensemble.n_trees):
        _, _, leaf, column = ensemble.tree(t)
        out[:, column] += leaf[leaf_indices(ensemble, t, X)]
    return out


def sse(pred: np.ndarray, y: np.ndarray) -> float:
    return float(((pred - y) ** 2).sum())


def assert_valid_tree(ensemble: TreeEnsemble, X: np.ndarray, y: np.ndarray) -> None:
    """Every leaf holds the mean of the training targets that reach it."""
    leaves = leaf_indices(ensemble, ensemble.n_trees - 1, X)
    _, _, leaf, _ = ensemble.tree(ensemble.n_trees - 1)
    for j in np.unique(leaves):
        assert leaf[j] == pytest.approx(y[leaves == j].mean(), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("depth", [1, 2, 3])
@pytest.mark.parametrize("n", [7, 40, 300])
def test_fit_matches_sklearn_sse_on_continuous_data(depth: int, n: int) -> None:
    rng = np.random.default_rng(depth * 1000 + n)
    X = rng.normal(size=(n, 4))
    y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2] + 0.3 * rng.normal(size=n)
    ensemble = TreeEnsemble(4, max_depth=depth)
    ours = ensemble.fit_tree(X, y)
    theirs = sse(DecisionTreeRegressor(max_depth=depth, random_state=0).fit(X, y).predict(X), y)
    assert ours == pytest.approx(theirs, rel=1e-9, abs=1e-12)
    assert sse(ensemble.predict(X)[:, 0], y) == pytest.approx(ours, rel=1e-9, abs=1e-12)
    assert_valid_tree(ensemble, X, y)


def test_depth_one_tree_equals_sklearn_stump_everywhere() -> None:
    rng = np.random.default_rng(1)
    X, y = rng.normal(size=(100, 3)), rng.normal(size=100)
    ensemble = TreeEnsemble(3, max_depth=1)
    ensemble.fit_tree(X, y)
    stump = DecisionTreeRegressor(max_depth=1).fit(X, y)
    X_new = rng.normal(size=(500, 3)) * 2
    np.testing.assert_allclose(ensemble.predict(X_new)[:, 0], stump.predict(X_new), rtol=1e-12)
    # the same midpoint, up to scikit-learn's float32 copy of X
    assert ensemble.tree(0)[1][0] == pytest.approx(stump.tree_.threshold[0], rel=1e-6)


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_tied_feature_values_are_no_worse_than_sklearn(depth: int) -> None:
    # Equal-gain splits are broken differently (scikit-learn shuffles features), which changes the
    # deeper levels either way; a stump is exact, deeper trees must be as good in total.
    rng = np.random.default_rng(depth)
    ours_total = theirs_total = 0.0
    for trial in range(50):
        X = rng.integers(0, 3, size=(30, 3)).astype(float)
        y = rng.integers(0, 2, size=30) + (trial % 2) * X[:, 0]
        ensemble = TreeEnsemble(3, max_depth=depth)
        ours = ensemble.fit_tree(X, y)
        theirs = sse(DecisionTreeRegressor(max_depth=depth, random_state=0).fit(X, y).predict(X), y)
        if depth == 1:
            assert ours <= theirs + 1e-9
        ours_total += ours
        theirs_total += theirs
        assert_valid_tree(ensemble, X, y)
        assert sse(ensemble.predict(X)[:, 0], y) == pytest.approx(ours, rel=1e-9, abs=1e-12)
    assert ours_total <= 1.005 * theirs_total


def test_zero_gain_root_split_is_taken_so_xor_is_learned() -> None:
    X = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]] * 5)
    y = np.logical_xor(X[:, 0], X[:, 1]).astype(float)
    ensemble = TreeEnsemble(2, max_depth=2)
    assert ensemble.fit_tree(X, y) == 0.0
    np.testing.assert_array_equal(ensemble.predict(X)[:, 0], y)


def test_constant_target_and_constant_features_make_one_leaf() -> None:
    rng = np.random.default_rng(2)
    X = rng.normal(size=(20, 3))
    ensemble = TreeEnsemble(3, max_depth=3)
    assert ensemble.fit_tree(X, np.full(20, 2.5)) == 0.0
    feature, threshold, leaf, _ = ensemble.tree(0)
    assert np.all(np.isinf(threshold)) and np.all(leaf == 2.5)
    y = rng.normal(size=20)
    assert ensemble.fit_tree(np.ones((20, 3)), y) == pytest.approx(sse(y.mean(), y))
    np.testing.assert_allclose(ensemble.tree(1)[2], y.mean())


def test_tiny_inputs() -> None:
    ensemble = TreeEnsemble(3, max_depth=2)
    assert ensemble.fit_tree([[1.0, 2.0, 3.0]], [4.0]) == 0.0
    np.testing.assert_array_equal(ensemble.predict(np.zeros((3, 3))), [[4.0]] * 3)
    X2 = np.array([[0.0, 5.0, 1.0], [1.0, 5.0, 1.0]])
    assert ensemble.fit_tree(X2, [1.0, 3.0]) == 0.0
    assert ensemble.fit_tree(np.ones((2, 3)), [1.0, 3.0]) == 2.0
    assert ensemble.tree(2)[2].tolist() == [2.0] * 4
    np.testing.assert_array_equal(ensemble.predict(X2)[:, 0], [4.0 + 1 + 2, 4.0 + 3 + 2])
    with pytest.raises(ValueError, match="0 rows"):
        ensemble.fit_tree(np.empty((0, 3)), [])


def test_integer_sample_weights_equal_repeated_rows() -> None:
    rng = np.random.default_rng(3)
    X, y = rng.normal(size=(40, 3)), rng.normal(size=40)
    counts = rng.integers(0, 4, size=40)
    weighted = TreeEnsemble(3)
    repeated = TreeEnsemble(3)
    ours = weighted.fit_tree(X, y, sample_weight=counts)
    assert ours == pytest.approx(repeated.fit_tree(np.repeat(X, counts, 0), np.repeat(y, counts)))
    np.testing.assert_allclose(weighted.predict(X), repeated.predict(X))
    sk = DecisionTreeRegressor(max_depth=2).fit(X, y, sample_weight=counts)
    assert ours == pytest.approx(float((counts * (sk.predict(X) - y) ** 2).sum()), rel=1e-9)
    with pytest.raises(ValueError, match="sample_weight"):
        weighted.fit_tree(X, y, sample_weight=-counts)


def test_ensemble_predict_is_the_sum_of_its_trees_past_initial_capacity() -> None:
    rng = np.random.default_rng(4)
    ensemble = TreeEnsemble(5, n_outputs=3, max_depth=2)
    ensemble.bias = [0.5, -1.0, 2.0]
    for t in range(50):
        X, y = rng.normal(size=(15, 5)), rng.normal(size=15)
        ensemble.fit_tree(X, y, weight=0.3 + t / 100, output=t % 3)
    assert ensemble.n_trees == 50
    X_new = rng.normal(size=(64, 5))
    expected = python_predict(ensemble, X_new)
    np.testing.assert_allclose(ensemble.predict(X_new), expected, rtol=1e-12, atol=1e-12)
    for row, out in zip(X_new, ensemble.predict(X_new), strict=True):
        np.testing.assert_array_equal(ensemble.predict_row(row), out)


@pytest.mark.parametrize("depth", [2, 3])
def test_prediction_with_a_prefix_and_training_fit_equal_the_separate_calls(depth: int) -> None:
    rng = np.random.default_rng(9)
    ensemble = TreeEnsemble(3, n_outputs=2, max_depth=depth)
    ensemble.bias = [0.25, -0.5]
    X = np.round(rng.normal(size=(40, 3)), 1)
    for t in range(9):
        y = rng.normal(size=40)
        pred = np.empty(40)
        ensemble.fit_tree(X, y, weight=0.3, output=t % 2, pred=pred)
        # The unscaled fit at every training row: what the new tree adds, over its weight.
        added = ensemble.predict_range(X, ensemble.n_trees - 1, ensemble.n_trees, False)
        np.testing.assert_array_equal(0.0 + pred * 0.3, added[:, t % 2])
    X_new = rng.normal(size=(25, 3))
    for prefix in (0, 4, 9):
        full, first = ensemble.predict_with_prefix(X_new, prefix)
        np.testing.assert_array_equal(full, ensemble.predict(X_new))
        np.testing.assert_array_equal(first, ensemble.predict(X_new, n_trees=prefix))
    with pytest.raises(ValueError, match="prefix"):
        ensemble.predict_with_prefix(X_new, 10)
    with pytest.raises(ValueError, match="pred"):
        ensemble.fit_tree(X, rng.normal(size=40), pred=np.empty(39))


def test_fits_beyond_the_fitters_int32_row_numbers_are_refused(monkeypatch) -> None:
    from geql.trees import ensemble as module

    monkeypatch.setattr(module, "MAX_FIT_ROWS", 5)
    ensemble = TreeEnsemble(2)
    ensemble.fit_tree(np.zeros((5, 2)), np.arange(5.0))
    with pytest.raises(ValueError, match="more than 5 rows"):
        ensemble.fit_tree(np.zeros((6, 2)), np.arange(6.0))
    assert ensemble.n_trees == 1


def test_fits_match_a_plain_python_cart_bit_for_bit() -> None:
    """The kernel's sorted-segment bookkeeping against a direct search over every split."""
    rng = np.random.default_rng(12)
    for trial in range(40):
        n, n_features = int(rng.integers(2, 60)), int(rng.integers(1, 4))
        X = np.round(rng.normal(size=(n, n_features)), int(rng.integers(0, 2)))
        y = np.round(rng.normal(size=n), 2)
        w = rng.integers(0, 3, size=n).astype(float) if trial % 2 else None
        if w is not None and w.sum() == 0:
            w[0] = 1.0
        ensemble = TreeEnsemble(n_features, max_depth=1)
        ensemble.fit_tree(X, y, sample_weight=w)
        weights = np.ones(n) if w is None else w
        feature, threshold, leaf, _ = ensemble.tree(0)
        # The best stump by brute force: every feature, every midpoint of distinct values.
        best, best_gain = None, -np.inf
        for f in range(n_features):
            values = np.unique(X[weights > 0, f])
            for lo, hi in zip(values[:-1], values[1:], strict=True):
                left = (X[:, f] <= lo) & (weights > 0)
                right = (X[:, f] >= hi) & (weights > 0)
                gain = sum((weights[s] * y[s]).sum() ** 2 / weights[s].sum() for s in (left, right))
                if gain > best_gain + 1e-9:
                    best, best_gain = (f, lo / 2 + hi / 2), gain
        if best is None:
            assert threshold[0] == np.inf
        else:
            assert (feature[0], threshold[0]) == best
            goes_left = X[:, best[0]] <= best[1]
            for side, value in ((goes_left, leaf[0]), (~goes_left, leaf[1])):
                side = side & (weights > 0)
                expected = (weights[side] * y[side]).sum() / weights[side].sum()
                assert value == pytest.approx(expected, abs=1e-12)


def test_depth_two_path_equals_the_general_fitter_bit_for_bit() -> None:
    """The booster's depth-2 path (no partition) against the general segment partitioning.

    An explicit feature order per node (every feature, in order) searches the same splits but
    takes the general path; every output must agree to the last bit: splits, thresholds, scaled
    leaves, the training fit and the SSE, over ties, constant targets and features, one-row and
    two-row fits, a shallower ``fit_depth``, the L2 penalty, with and without a presort.
    """
    rng = np.random.default_rng(31)
    none_float, none_int = np.empty(0), np.empty((0, 0), np.int64)
    fast_cases = 0
    for trial in range(600):
        n = int(rng.choice([1, 2, 3, 5, 13, 80, 700]))
        n_features = int(rng.integers(1, 5))
        X = rng.normal(size=(n, n_features))
        if trial % 3 == 1:
            X = np.round(X, 1)
        elif trial % 3 == 2:
            X = rng.integers(0, 3, size=(n, n_features)).astype(float)
        y = np.sin(X[:, 0]) + X[:, -1] * X[:, n_features // 2] + 0.1 * rng.normal(size=n)
        if trial % 5 == 4:
            y = np.round(y)
        if trial % 7 == 6:
            y[:] = 1.0
        presorted = tree_fit.presort(X) if trial % 4 else none_int
        l2, fit_depth = [0.0, 10.0, 1.5][trial % 3], [2, 2, 1, 0][trial % 4]
        scale = [1.0, 0.2][trial % 2]
        results = []
        for feature_order in (none_int, np.tile(np.arange(n_features), (3, 1))):
            feature = np.zeros((1, 3), np.int64)
            threshold, leaf, pred = np.zeros((1, 3)), np.zeros((1, 4)), np.empty(n)
            out = tree_fit.fit_tree_kernel(
                X, y, none_float, presorted, feature_order, n_features, fit_depth, scale,
                feature, threshold, leaf, 0, pred, l2,
            )  # fmt: skip
            results.append([a.tobytes() for a in (feature, threshold, leaf, pred, np.float64(out))])
        assert results[0] == results[1], trial
        fast_cases += bool(np.isfinite(threshold).any())
    assert fast_cases > 300  # most fits split their root, so the depth-2 path ran


@pytest.mark.parametrize("l2", [0.5, 4.0])
def test_l2_regularized_stumps_match_a_brute_force_search(l2: float) -> None:
    """Leaves ``sum(w y) / (sum(w) + l2)``; the split by the penalized gain on centred sums."""
    rng = np.random.default_rng(13)
    for trial in range(40):
        n, n_features = int(rng.integers(2, 60)), int(rng.integers(1, 4))
        X = np.round(rng.normal(size=(n, n_features)), int(rng.integers(0, 2)))
        y = np.round(rng.normal(size=n), 2) + 0.5
        weights = rng.integers(0, 3, size=n).astype(float) if trial % 2 else np.ones(n)
        weights[0] = max(weights[0], 1.0)
        ensemble = TreeEnsemble(n_features, max_depth=1)
        ensemble.fit_tree(X, y, sample_weight=weights, l2_regularization=l2)
        feature, threshold, leaf, _ = ensemble.tree(0)
        live = weights > 0
        mean = (weights[live] * y[live]).sum() / weights[live].sum()
        best, best_gain = None, -np.inf
        for f in range(n_features):
            values = np.unique(X[live, f])
            for lo, hi in zip(values[:-1], values[1:], strict=True):
                sides = ((X[:, f] <= lo) & live, (X[:, f] >= hi) & live)
                gain = sum(
                    (weights[s] * (y[s] - mean)).sum() ** 2 / (weights[s].sum() + l2) for s in sides
                )
                if gain > best_gain + 1e-9:
                    best, best_gain = (f, lo / 2 + hi / 2), gain
        goes_left = np.ones(n, bool) if best is None else X[:, best[0]] <= best[1]
        if best is not None:
            assert (feature[0], threshold[0]) == best
        for side, value in ((goes_left, leaf[0]), (~goes_left, leaf[1])):
            side = side & live
            if side.any():
                expected = (weights[side] * y[side]).sum() / (weights[side].sum() + l2)
                assert value == pytest.approx(expected, abs=1e-12)


def test_l2_regularization_zero_is_plain_least_squares_and_bad_values_are_refused() -> None:
    rng = np.random.default_rng(14)
    X, y = rng.normal(size=(200, 3)), rng.normal(size=200)
    plain, zero, shrunk = (TreeEnsemble(3, 1, 2) for _ in range(3))
    plain.fit_tree(X, y)
    zero.fit_tree(X, y, l2_regularization=0)
    for a, b in zip(plain.tree(0), zero.tree(0), strict=True):
        np.testing.assert_array_equal(a, b)
    shrunk.fit_tree(X, y, l2_regularization=1e9)  # a huge penalty: every leaf nearly 0
    assert np.abs(shrunk.predict(X)).max() < 1e-6
    for bad in (-1.0, float("nan"), float("inf"), True, "1"):
        with pytest.raises(ConfigError, match="l2_regularization"):
            TreeEnsemble(3).fit_tree(X, y, l2_regularization=bad)


@pytest.mark.parametrize("depth", [1, 3])
def test_other_depths_predict_and_predict_row(depth: int) -> None:
    rng = np.random.default_rng(5)
    ensemble = TreeEnsemble(4, n_outputs=2, max_depth=depth)
    for t in range(12):
        ensemble.fit_tree(rng.normal(size=(30, 4)), rng.normal(size=30), 0.5, output=t % 2)
    X_new = rng.normal(size=(20, 4))
    np.testing.assert_allclose(ensemble.predict(X_new), python_predict(ensemble, X_new))
    np.testing.assert_array_equal(ensemble.predict_row(X_new[3]), ensemble.predict(X_new)[3])


def test_shallower_fit_and_add_tree() -> None:
    rng = np.random.default_rng(6)
    X, y = rng.normal(size=(50, 2)), rng.normal(size=50)
    deep = TreeEnsemble(2, max_depth=3)
    stump_sse = deep.fit_tree(X, y, max_depth=1)
    reference = TreeEnsemble(2, max_depth=1)
    assert stump_sse == reference.fit_tree(X, y)
    np.testing.assert_allclose(deep.predict(X), reference.predict(X))
    ensemble = TreeEnsemble(2, max_depth=2)
    ensemble.add_tree([0, 1, 0], [0.0, -1.0, np.inf], [1.0, 2.0, 3.0, 3.0], weight=2.0)
    np.testing.assert_array_equal(ensemble.predict([[-1, -2], [-1, 0], [1, 9]])[:, 0], [2, 4, 6])
    with pytest.raises(ValueError, match="features"):
        ensemble.add_tree([0, 2, 0], [0.0, 0.0, 0.0], [1.0] * 4)
    with pytest.raises(ValueError, match="shape"):
        ensemble.add_tree([0, 1], [0.0, 0.0], [1.0] * 4)
    with pytest.raises(ValueError, match="output"):
        ensemble.fit_tree(X, y, output=1)


def test_inputs_are_converted_before_reaching_numba() -> None:
    rng = np.random.default_rng(7)
    ensemble = TreeEnsemble(3, n_outputs=2)
    X = rng.normal(size=(10, 3))
    ensemble.fit_tree(X, rng.normal(size=10), output=1)
    expected = ensemble.predict(X)
    np.testing.assert_array_equal(ensemble.predict(X.tolist()), expected)
    np.testing.assert_array_equal(ensemble.predict(X.astype(object)), expected)
    np.testing.assert_array_equal(ensemble.predict(np.asfortranarray(X)), expected)
    np.testing.assert_array_equal(ensemble.predict_row(list(X[0])), expected[0])
    np.testing.assert_array_equal(ensemble.predict_row(X[2].astype(">f8")), expected[2])
    np.testing.assert_array_equal(
        ensemble.predict_row(X[0].astype(np.float32)),
        ensemble.predict_row(X[0].astype(np.float32).astype(float)),
    )
    ensemble.predict(np.ones((2, 3), dtype=np.int64))
    np.testing.assert_array_equal(ensemble.predict_row(np.asfortranarray(X)[1]), expected[1])
    with pytest.raises(ValueError):
        ensemble.predict(np.array([["a", "b", "c"]], dtype=object))
    with pytest.raises(ValueError, match="shape"):
        ensemble.predict(np.ones((2, 4)))
    with pytest.raises(ValueError, match="shape"):
        ensemble.predict_row(np.ones(2))
    with pytest.raises(ValueError, match="NaN"):
        ensemble.fit_tree([[np.nan, 0, 0]], [1.0])
    with pytest.raises(ValueError, match="NaN"):
        ensemble.fit_tree([[0, 0, 0]], [np.inf])
    ensemble.fit_tree(X.astype(np.float32), np.arange(10), weight=1, output=np.int64(0))
    for kernel in (tree_fit.predict_rows, tree_fit.predict_one, tree_fit.fit_tree_kernel):
        for signature in kernel.signatures:
            assert "float64" in str(signature[0]) and "pyobject" not in str(signature)
    for signature in tree_fit.fit_tree_kernel.signatures:
        assert str(signature[1]) == "array(float64, 1d, C)" and str(signature[7]) == "float64"


def test_hyperparameters_are_validated() -> None:
    for kwargs in ({"n_features": 0}, {"n_features": 2, "max_depth": 0}, {"n_features": 2.5}):
        with pytest.raises(ConfigError):
            TreeEnsemble(**kwargs)
    with pytest.raises(ConfigError, match="max_depth"):
        TreeEnsemble(2, max_depth=2).fit_tree([[0, 0]], [0], max_depth=3)
    with pytest.raises(ValueError, match="bias"):
        TreeEnsemble(2, n_outputs=2).bias = [1.0, 2.0, 3.0]


def fitted_ensemble() -> TreeEnsemble:
    rng = np.random.default_rng(8)
    ensemble = TreeEnsemble(3, n_outputs=2)
    ensemble.bias = [0.25, -0.5]
    for t in range(11):
        ensemble.fit_tree(rng.normal(size=(20, 3)), rng.normal(size=20), 0.1, output=t % 2)
    return ensemble


def test_save_load_and_copy_round_trip(tmp_path) -> None:
    ensemble = fitted_ensemble()
    X = np.random.default_rng(9).normal(size=(100, 3))
    path = tmp_path / "model.npz"
    ensemble.save(path)
    loaded = TreeEnsemble.load(path)
    np.testing.assert_array_equal(loaded.predict(X), ensemble.predict(X))
    assert (loaded.n_trees, loaded.n_outputs, loaded.max_depth) == (11, 2, 2)
    twin = ensemble.copy()
    twin.fit_tree(X, X[:, 0])
    twin.bias[0] = 9.0
    assert ensemble.n_trees == 11 and ensemble.bias[0] == 0.25
    loaded.fit_tree(X, X[:, 1])  # a loaded ensemble keeps growing
    assert loaded.n_trees == 12


def test_arrays_with_prefix_embed_in_a_larger_file(tmp_path) -> None:
    ensemble = fitted_ensemble()
    arrays = {"other": np.arange(3), **ensemble.to_arrays("q_")}
    assert all(key.startswith("q_") for key in arrays if key != "other")
    np.savez(tmp_path / "agent.npz", **arrays)
    with np.load(tmp_path / "agent.npz", allow_pickle=False) as npz:
        restored = TreeEnsemble.from_arrays(npz, prefix="q_")
    X = np.random.default_rng(10).normal(size=(30, 3))
    np.testing.assert_array_equal(restored.predict(X), ensemble.predict(X))
    with pytest.raises(CorruptFileError, match="q_feature"):
        TreeEnsemble.from_arrays({k: v for k, v in arrays.items() if k != "q_feature"}, "q_")


def damaged_files(tmp_path):
    good = tmp_path / "good.npz"
    fitted_ensemble().save(good)
    data = good.read_bytes()
    arrays = dict(np.load(good))
    yield "truncated", data[: len(data) // 2]
    yield "text", b"this is not an npz file\n"
    yield "empty", b""
    for name, change in [
        ("missing key", lambda a: a.pop("leaf")),
        ("wrong shape", lambda a: a.update(leaf=a["leaf"][:, :3])),
        ("wrong tree count", lambda a: a.update(output=a["output"][:5])),
        ("bad feature", lambda a: a.update(feature=a["feature"] + 7)),
        ("bad output", lambda a: a.update(output=a["output"] + 2)),
        ("float features", lambda a: a.update(feature=a["feature"].astype(float))),
        ("bad meta", lambda a: a.update(meta=np.array([1, 3]))),
        ("bad version", lambda a: a.update(meta=np.array([99, 3, 2, 2]))),
        ("nan leaf", lambda a: a["leaf"].__setitem__((0, 0), np.nan)),
        ("object array", lambda a: a.update(bias=np.array([None, 1], dtype=object))),
    ]:
        changed = {k: v.copy() for k, v in arrays.items()}
        change(changed)
        path = tmp_path / "changed.npz"
        np.savez(path, **changed)
        yield name, path.read_bytes()


def test_damaged_files_raise_corrupt_file_error_naming_the_file(tmp_path) -> None:
    for index, (name, content) in enumerate(damaged_files(tmp_path)):
        path = tmp_path / f"damaged-{index}.npz"
        path.write_bytes(content)
        with pytest.raises(CorruptFileError, match=f"damaged-{index}") as info:
            TreeEnsemble.load(path)
        assert info.value is not None, name
    with pytest.raises(CorruptFileError, match="nowhere.npz"):
        TreeEnsemble.load(tmp_path / "nowhere.npz")


@pytest.mark.parametrize(("depth", "rate"), [(1, 0.3), (2, 0.1), (3, 0.05)])
def test_gradient_boosting_matches_sklearn_training_error(depth: int, rate: float) -> None:
    rng = np.random.default_rng(depth)
    X = rng.uniform(-2, 2, size=(120, 3))
    y = np.sin(X[:, 0]) * X[:, 1] + 0.2 * rng.normal(size=120)
    ours = gradient_boosting(X, y, n_trees=100, learning_rate=rate, max_depth=depth)
    sk = GradientBoostingRegressor(
        loss="squared_error", max_depth=depth, n_estimators=100, learning_rate=rate,
        subsample=1.0, random_state=0,
    ).fit(X, y)  # fmt: skip
    ours_mse = np.mean((ours.predict(X)[:, 0] - y) ** 2)
    sk_mse = np.mean((sk.predict(X) - y) ** 2)
    assert ours_mse == pytest.approx(sk_mse, rel=1e-6)
    assert ours.n_trees == 100 and ours.bias[0] == pytest.approx(y.mean())


def test_batch_models_fill_one_column_each_of_a_shared_ensemble() -> None:
    rng = np.random.default_rng(11)
    X = rng.normal(size=(80, 3))
    y0, y1 = X[:, 0] ** 2, X[:, 1] - X[:, 2]
    shared = TreeEnsemble(3, n_outputs=2)
    gradient_boosting(X, y0, 30, ensemble=shared, output=0)
    gradient_boosting(X, y1, 30, ensemble=shared, output=1)
    alone = gradient_boosting(X, y1, 30)
    np.testing.assert_allclose(shared.predict(X)[:, 1], alone.predict(X)[:, 0], rtol=1e-12)
    forest = TreeEnsemble(3, n_outputs=2, max_depth=3)
    random_forest(X, y1, 20, max_depth=3, rng=np.random.default_rng(0), ensemble=forest, output=1)
    assert np.all(forest.predict(X)[:, 0] == 0.0) and forest.n_trees == 20
    with pytest.raises(ConfigError, match="features"):
        gradient_boosting(X[:, :2], y0, 5, ensemble=shared)
    with pytest.raises(ConfigError, match="output"):
        gradient_boosting(X, y0, 5, ensemble=shared, output=2)
    with pytest.raises(ConfigError, match="learning_rate"):
        gradient_boosting(X, y0, 5, learning_rate=0.0)


def test_random_forest_is_reproducible_and_as_good_as_sklearn() -> None:
    rng = np.random.default_rng(12)
    X = rng.uniform(-2, 2, size=(600, 4))
    y = np.sin(X[:, 0]) * X[:, 1] + 0.5 * X[:, 2] + 0.3 * rng.normal(size=600)
    X_train, y_train, X_test, y_test = X[:300], y[:300], X[300:], y[300:]
    first = random_forest(X_train, y_train, 200, max_depth=4, rng=np.random.default_rng(5))
    again = random_forest(X_train, y_train, 200, max_depth=4, rng=np.random.default_rng(5))
    other = random_forest(X_train, y_train, 200, max_depth=4, rng=np.random.default_rng(6))
    np.testing.assert_array_equal(first.predict(X_test), again.predict(X_test))
    assert not np.array_equal(first.predict(X_test), other.predict(X_test))
    ours = np.mean((first.predict(X_test)[:, 0] - y_test) ** 2)
    sk = RandomForestRegressor(200, max_depth=4, random_state=0).fit(X_train, y_train)
    theirs = np.mean((sk.predict(X_test) - y_test) ** 2)
    assert ours == pytest.approx(theirs, rel=0.1)
    subsampled = random_forest(
        X_train, y_train, 200, max_depth=4, rng=np.random.default_rng(5), max_features=0.5
    )
    sk_sub = RandomForestRegressor(200, max_depth=4, max_features=0.5, random_state=0)
    theirs_sub = np.mean((sk_sub.fit(X_train, y_train).predict(X_test) - y_test) ** 2)
    ours_sub = np.mean((subsampled.predict(X_test)[:, 0] - y_test) ** 2)
    assert ours_sub == pytest.approx(theirs_sub, rel=0.1)
    with pytest.raises(ConfigError, match="rng"):
        random_forest(X_train, y_train, 5, rng=5)
    with pytest.raises(ConfigError, match="max_features"):
        random_forest(X_train, y_train, 5, rng=np.random.default_rng(), max_features=0.0)


# -- histogram split search --------------------------------------------------------------------


def binned_fit(
    X: np.ndarray, y: np.ndarray, depth: int, max_bins: int = 256, rows=None, l2: float = 0.0
):
    bins = FeatureBins(X.shape[1], max_bins).fit(X)
    codes = bins.codes(X)
    rows = np.arange(len(X)) if rows is None else rows
    ensemble = TreeEnsemble(X.shape[1], 1, depth)
    pred = np.empty(len(rows))
    error = ensemble.fit_tree_binned(
        bins, codes, rows, y[rows], weight=1.0, pred=pred, l2_regularization=l2
    )
    return ensemble, error, pred


@pytest.mark.parametrize("depth", [1, 2, 3])
@pytest.mark.parametrize("l2", [0.0, 3.0])
def test_histogram_tree_equals_the_exact_tree_when_features_have_few_values(
    depth: int, l2: float
) -> None:
    rng = np.random.default_rng(3)
    for _ in range(60):
        n, n_features = int(rng.integers(2, 300)), int(rng.integers(1, 5))
        X = rng.integers(0, int(rng.integers(2, 40)), (n, n_features)).astype(float)
        y = rng.normal(size=n) + X[:, 0]
        exact = TreeEnsemble(n_features, 1, depth)
        exact_error = exact.fit_tree(X, y, l2_regularization=l2)
        binned, error, pred = binned_fit(X, y, depth, l2=l2)
        assert error == pytest.approx(exact_error, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(binned.predict(X), exact.predict(X), atol=1e-9)
        np.testing.assert_allclose(pred, binned.predict(X)[:, 0], atol=1e-12)
        if not l2:
            assert_valid_tree(binned, X, y)


def test_histogram_tree_on_continuous_data_is_close_to_exact_and_consistent() -> None:
    rng = np.random.default_rng(4)
    X = rng.normal(size=(5000, 4))
    y = np.sin(2 * X[:, 0]) + X[:, 1] + rng.normal(size=5000) * 0.1
    exact = TreeEnsemble(4, 1, 2)
    exact_error = exact.fit_tree(X, y)
    binned, error, pred = binned_fit(X, y, 2)
    assert exact_error <= error <= 1.01 * exact_error
    # The thresholds are the bin edges: the raw-feature tree puts every row where its codes did.
    np.testing.assert_array_equal(pred, binned.predict(X)[:, 0])
    assert_valid_tree(binned, X, y)
    coarse = FeatureBins(4, 8).fit(X)
    assert coarse.n_edges.max() <= 7 and coarse.codes(X).max() <= 7


def test_histogram_tree_fits_a_subset_of_rows_and_constant_targets_make_one_leaf() -> None:
    rng = np.random.default_rng(5)
    X = rng.normal(size=(400, 3))
    y = X[:, 2] * 3.0
    rows = np.flatnonzero(X[:, 0] > 0)
    binned, _, pred = binned_fit(X, y, 2, rows=rows)
    exact = TreeEnsemble(3, 1, 2)
    exact.fit_tree(X[rows], y[rows])
    assert sse(pred, y[rows]) <= 1.05 * sse(exact.predict(X[rows])[:, 0], y[rows])
    flat, error, pred = binned_fit(X, np.full(400, 2.5), 2)
    assert error == 0.0 and np.all(flat.predict(X) == 2.5)


def test_histogram_inputs_are_checked() -> None:
    X = np.arange(10.0).reshape(5, 2)
    bins = FeatureBins(2).fit(X)
    with pytest.raises(ValueError, match="NaN"):
        bins.codes(np.array([[np.nan, 1.0]]))
    ensemble = TreeEnsemble(2, 1, 2)
    codes, rows = bins.codes(X), np.arange(5)
    with pytest.raises(ValueError, match="NaN"):
        ensemble.fit_tree_binned(bins, codes, rows, np.array([1, 2, np.inf, 4, 5.0]))
    with pytest.raises(ValueError, match="0 rows"):
        ensemble.fit_tree_binned(bins, codes, rows[:0], np.empty(0))
    with pytest.raises(ValueError, match="max_bins"):
        FeatureBins(2, 1)
    assert ensemble.n_trees == 0
