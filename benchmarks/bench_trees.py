"""TreeEnsemble against scikit-learn and LightGBM, measured side by side in one run.

1. One greedy step (Q-values of every action for one state) with 500 depth-2 trees per action.
2. Fitting one depth-2 tree (GEQL's per-episode update) on a few rows.
3. The batch baselines: 500-tree gradient boosting and random forests, with training MSE.

Every time is the best of several repetitions after a warm-up (numba compiled first). Run:
``.venv/bin/python benchmarks/bench_trees.py [--quick]``; prints one Markdown table.
"""

from __future__ import annotations

import argparse
import timeit
import warnings

import numpy as np
from sklearn.ensemble import GradientBoostingRegressor, RandomForestRegressor
from sklearn.tree import DecisionTreeRegressor

from geql.trees import TreeEnsemble, gradient_boosting, random_forest

try:
    import lightgbm
except ImportError:  # LightGBM is a dev extra; its rows are skipped without it
    lightgbm = None


def best_time(fn, budget: float, rounds: int = 5) -> float:
    """Seconds per call: the best of ``rounds`` rounds after one warm-up call; fast calls are
    repeated within a round until it lasts about ``budget / rounds`` seconds."""
    fn()
    first = timeit.timeit(fn, number=1)
    if first * rounds >= budget:  # a slow call: single calls are precise enough
        return min([first] + [timeit.timeit(fn, number=1) for _ in range(rounds - 1)])
    number = max(1, int(budget / rounds / max(first, 1e-7)))
    return min(timeit.repeat(fn, number=number, repeat=rounds)) / number


def fmt(seconds: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds * 1e9:.3g} ns"


def task(rng: np.random.Generator, n: int, n_features: int) -> tuple[np.ndarray, np.ndarray]:
    X = rng.uniform(-1, 1, size=(n, n_features))
    y = np.sin(3 * X[:, 0]) + X[:, 1] * X[:, -1] + 0.1 * rng.normal(size=n)
    return X, y


def lightgbm_model(X: np.ndarray, y: np.ndarray, n_trees: int):
    params = {
        "objective": "regression", "num_leaves": 4, "max_depth": 2, "learning_rate": 0.1,
        "min_data_in_leaf": 1, "min_sum_hessian_in_leaf": 0.0, "min_data_in_bin": 1,
        "lambda_l2": 0.0, "num_threads": 1, "verbose": -1, "deterministic": True,
    }  # fmt: skip
    return lightgbm.train(params, lightgbm.Dataset(X, y), num_boost_round=n_trees)


def greedy_step_rows(rng, n_features: int, n_trees: int, budget: float) -> list[tuple]:
    n_actions = 2
    ensemble = TreeEnsemble(n_features, n_outputs=n_actions)
    sk_models, lgb_models = [], []
    for action in range(n_actions):
        X, y = task(rng, 300, n_features)
        gradient_boosting(X, y + action, n_trees, ensemble=ensemble, output=action)
        sk_models.append(
            GradientBoostingRegressor(max_depth=2, n_estimators=n_trees, random_state=0).fit(X, y)
        )
        if lightgbm is not None:
            lgb_models.append(lightgbm_model(X, y, n_trees))
    x = rng.uniform(-1, 1, size=n_features)
    row = x.reshape(1, -1)
    trees = [tree for model in sk_models for tree in model.estimators_[:, 0]]
    ours = best_time(lambda: ensemble.predict_row(x), budget)
    rows = [(f"greedy step, {n_features} features", "ours predict_row", ours, None)]
    loop = best_time(lambda: [tree.predict(row) for tree in trees], budget)
    rows.append(("", f"python loop over {len(trees)} sklearn trees", loop, loop / ours))
    sk = best_time(lambda: [model.predict(row) for model in sk_models], budget)
    rows.append(("", "sklearn GradientBoostingRegressor.predict x2", sk, sk / ours))
    if lgb_models:
        lgb = best_time(lambda: [model.predict(row, num_threads=1) for model in lgb_models], budget)
        rows.append(("", "LightGBM Booster.predict x2", lgb, lgb / ours))
    batch = rng.uniform(-1, 1, size=(1000, n_features))
    ours_batch = best_time(lambda: ensemble.predict(batch), budget)
    rows.append(("  1000 states", "ours predict", ours_batch, None))
    sk_batch = best_time(lambda: [model.predict(batch) for model in sk_models], budget)
    rows.append(
        ("", "sklearn GradientBoostingRegressor.predict x2", sk_batch, sk_batch / ours_batch)
    )
    if lgb_models:
        lgb_batch = best_time(
            lambda: [model.predict(batch, num_threads=1) for model in lgb_models], budget
        )
        rows.append(("", "LightGBM Booster.predict x2", lgb_batch, lgb_batch / ours_batch))
    return rows


def fit_rows(rng, n: int, n_features: int, budget: float) -> list[tuple]:
    X, y = task(rng, n, n_features)
    ensemble = TreeEnsemble(n_features)
    ours = best_time(lambda: ensemble.fit_tree(X, y), budget)
    sk = best_time(lambda: DecisionTreeRegressor(max_depth=2).fit(X, y), budget)
    return [
        (f"fit 1 tree, {n} x {n_features}", "ours fit_tree", ours, None),
        ("", "sklearn DecisionTreeRegressor.fit", sk, sk / ours),
    ]


def batch_rows(rng, n: int, n_features: int, n_trees: int, budget: float) -> list[tuple]:
    X, y = task(rng, n, n_features)

    def mse(predict) -> str:
        return f"{np.mean((predict(X).reshape(-1) - y) ** 2):.6f}"

    label = f"{n_trees} trees, {n} x {n_features}"
    ours_gb = best_time(lambda: gradient_boosting(X, y, n_trees), budget)
    gb = gradient_boosting(X, y, n_trees)
    sk_gb_model = GradientBoostingRegressor(max_depth=2, n_estimators=n_trees, random_state=0)
    sk_gb = best_time(lambda: sk_gb_model.fit(X, y), budget)
    rows = [
        (f"boosting {label}", f"ours gradient_boosting (mse {mse(gb.predict)})", ours_gb, None),
        ("", f"sklearn GradientBoosting (mse {mse(sk_gb_model.predict)})", sk_gb, sk_gb / ours_gb),
    ]
    if lightgbm is not None:
        lgb = best_time(lambda: lightgbm_model(X, y, n_trees), budget)
        model = lightgbm_model(X, y, n_trees)
        rows.append(("", f"LightGBM train (mse {mse(model.predict)})", lgb, lgb / ours_gb))
    forest_rng = np.random.default_rng(0)
    ours_rf = best_time(lambda: random_forest(X, y, n_trees, rng=forest_rng), budget)
    rf = random_forest(X, y, n_trees, rng=forest_rng)
    sk_rf_model = RandomForestRegressor(n_trees, max_depth=2, random_state=0)
    sk_rf = best_time(lambda: sk_rf_model.fit(X, y), budget)
    rows += [
        (f"forest {label}", f"ours random_forest (mse {mse(rf.predict)})", ours_rf, None),
        ("", f"sklearn RandomForest (mse {mse(sk_rf_model.predict)})", sk_rf, sk_rf / ours_rf),
    ]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing rounds")
    args = parser.parse_args()
    budget = 0.05 if args.quick else 1.0
    warnings.filterwarnings("ignore", message="X does not have valid feature names")
    rng = np.random.default_rng(0)
    rows = []
    for n_features in (3, 127):
        rows += greedy_step_rows(rng, n_features, 500, budget)
    for n, n_features in ((2, 3), (10, 3), (100, 3), (100, 127)):
        rows += fit_rows(rng, n, n_features, budget)
    for n, n_features in ((100, 3), (400, 127)):
        rows += batch_rows(rng, n, n_features, 500, budget)
    print("| case | method | time | other / ours |")
    print("|---|---|---:|---:|")
    for case, method, seconds, ratio in rows:
        shown = "" if ratio is None else f"{ratio:,.1f}x"
        print(f"| {case} | {method} | {fmt(seconds)} | {shown} |")


if __name__ == "__main__":
    main()
