"""TreeEnsemble against scikit-learn and LightGBM, measured side by side in one run.

1. One greedy step (Q-values of every action for one state) with 500 depth-2 trees per action.
2. Fitting one depth-2 tree (GEQL's per-episode update) on a few rows.
3. The batch baselines: 500-tree gradient boosting and random forests, with training MSE.

Every time is the best of several repetitions after a warm-up (numba compiled first). Run:
``.venv/bin/python benchmarks/bench_trees.py [--quick] [--json PATH]``; prints one Markdown
table, and with ``--json`` also writes it for docs/data/ (``table_json.py``).
"""

from __future__ import annotations

import argparse
import timeit
import warnings

import numpy as np
import table_json
from sklearn.ensemble import GradientBoostingRegressor, RandomForestRegressor
from sklearn.tree import DecisionTreeRegressor

from geql.trees import TreeEnsemble, gradient_boosting, random_forest

try:
    import lightgbm
except ImportError:  # LightGBM is a dev extra; its rows are skipped without it
    lightgbm = None


def compare(case: str, methods: dict, budget: float, rounds: int = 5) -> list[tuple]:
    """Time each method (the first is ours) in interleaved rounds, so that load from other
    processes hits all of them alike; rows of (case, method, best seconds per call, ratio)."""
    numbers = {}
    for label, fn in methods.items():
        fn()  # warm-up: numba compilation, caches
        first = timeit.timeit(fn, number=1)
        numbers[label] = max(1, int(budget / rounds / len(methods) / max(first, 1e-7)))
    best = dict.fromkeys(methods, np.inf)
    for _ in range(rounds):
        for label, fn in methods.items():
            seconds = timeit.timeit(fn, number=numbers[label]) / numbers[label]
            best[label] = min(best[label], seconds)
    ours = best[next(iter(methods))]
    return [
        (case if i == 0 else "", label, seconds, None if i == 0 else seconds / ours)
        for i, (label, seconds) in enumerate(best.items())
    ]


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
    methods = {
        "ours predict_row": lambda: ensemble.predict_row(x),
        f"python loop over {len(trees)} sklearn trees": lambda: [t.predict(row) for t in trees],
        "sklearn GradientBoostingRegressor.predict x2": lambda: [m.predict(row) for m in sk_models],
    }
    if lgb_models:
        methods["LightGBM Booster.predict x2"] = lambda: [
            m.predict(row, num_threads=1) for m in lgb_models
        ]
    rows = compare(f"greedy step, {n_features} features", methods, budget)
    batch = rng.uniform(-1, 1, size=(1000, n_features))
    methods = {
        "ours predict": lambda: ensemble.predict(batch),
        "sklearn GradientBoostingRegressor.predict x2": lambda: [
            m.predict(batch) for m in sk_models
        ],
    }
    if lgb_models:
        methods["LightGBM Booster.predict x2"] = lambda: [
            m.predict(batch, num_threads=1) for m in lgb_models
        ]
    return rows + compare(f"1000 states, {n_features} features", methods, budget)


def fit_rows(rng, n: int, n_features: int, budget: float) -> list[tuple]:
    X, y = task(rng, n, n_features)
    ensemble = TreeEnsemble(n_features)
    methods = {
        "ours fit_tree": lambda: ensemble.fit_tree(X, y),
        "sklearn DecisionTreeRegressor.fit": lambda: DecisionTreeRegressor(max_depth=2).fit(X, y),
    }
    return compare(f"fit 1 tree, {n} x {n_features}", methods, budget)


def batch_rows(rng, n: int, n_features: int, n_trees: int, budget: float) -> list[tuple]:
    X, y = task(rng, n, n_features)

    def mse(predict) -> str:
        return f"{np.mean((predict(X).reshape(-1) - y) ** 2):.6f}"

    label = f"{n_trees} trees, {n} x {n_features}"
    sk_gb = GradientBoostingRegressor(max_depth=2, n_estimators=n_trees, random_state=0)
    boosters = {
        "ours gradient_boosting": lambda: gradient_boosting(X, y, n_trees),
        "sklearn GradientBoostingRegressor": lambda: sk_gb.fit(X, y),
    }
    if lightgbm is not None:
        boosters["LightGBM train"] = lambda: lightgbm_model(X, y, n_trees)
    forest_rng = np.random.default_rng(0)
    sk_rf = RandomForestRegressor(n_trees, max_depth=2, random_state=0)
    forests = {
        "ours random_forest": lambda: random_forest(X, y, n_trees, rng=forest_rng),
        "sklearn RandomForestRegressor": lambda: sk_rf.fit(X, y),
    }
    rounds = 2 if budget < 0.5 else 3  # these calls take up to seconds each
    rows = compare(f"boosting {label}", boosters, budget, rounds)
    rows += compare(f"forest {label}", forests, budget, rounds)
    # Training error of each, from one more fit, beside its time: equal quality at that speed.
    models = [fn() for fn in boosters.values()] + [fn() for fn in forests.values()]
    return [
        (case, f"{method} (train mse {mse(model.predict)})", seconds, ratio)
        for (case, method, seconds, ratio), model in zip(rows, models, strict=True)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing rounds")
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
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
    out = table_json.Recorder(args.json, "benchmarks/bench_trees.py")
    out("| case | method | time | other / ours |")
    out("|---|---|---:|---:|")
    for case, method, seconds, ratio in rows:
        shown = "" if ratio is None else f"{ratio:,.1f}x"
        out(f"| {case} | {method} | {fmt(seconds)} | {shown} |")
    out.write()


if __name__ == "__main__":
    main()
