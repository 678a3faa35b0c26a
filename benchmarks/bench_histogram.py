"""Exact against histogram split search, side by side: one tree, and a whole CartPole run.

Rows:

- fitting one depth-2 tree to n rows (the size of geql's training window) with 4 features
  (CartPole) and 127 (the visual features): the exact fitter with its sort of every column
  (what the booster pays once per episode), the exact fitter given the sort (what each further
  round of that episode pays; its depth-2 path), the same fit through the general path that
  partitions every feature's order at each split (what a deeper tree takes; forced by an
  explicit feature order), and the histogram fitter at 256 and 1024 bins given the codes;
- the booster under geql's default preset on CartPole-v1 for 30,000 env steps, with exact
  splits and with ``max_bins = 256`` and ``1024``: training wall time.

Each time is the best of ``--rounds`` interleaved rounds; "/ hist" divides by the histogram fit
at 1024 bins (or the 1024-bin run) of the same rounds. Usage:
``python benchmarks/bench_histogram.py [--rows 30000] [--rounds 3] [--skip-cartpole]
[--json PATH]`` (``--json`` also writes the table for docs/data/, ``table_json.py``).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.cli.types import positive_int
from geql.trees import FeatureBins, TreeEnsemble, presort
from geql.trees._kernels import fit_tree_kernel  # the kernel itself is what is timed


def _tree_cases(n: int, n_features: int) -> dict[str, Callable[[], object]]:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(n, n_features))
    y = np.sin(2 * X[:, 0]) + X[:, -1] ** 2 + rng.normal(size=n)
    order = presort(X)
    rows = np.arange(n)
    ensemble = TreeEnsemble(n_features, 1, 2)
    cases: dict[str, Callable[[], object]] = {
        "exact, sorting the columns": lambda: ensemble.fit_tree(X, y, presorted=presort(X)),
        "exact, given the sort": lambda: ensemble.fit_tree(X, y, presorted=order),
        "exact, given the sort, general path": lambda: _general_path(X, y, order),
    }
    for bins in (256, 1024):
        binning = FeatureBins(n_features, bins).fit(X)
        codes = binning.codes(X)
        cases[f"histogram, {bins} bins"] = lambda b=binning, c=codes: ensemble.fit_tree_binned(
            b, c, rows, y
        )
    return cases


def _general_path(X: np.ndarray, y: np.ndarray, order: np.ndarray) -> float:
    """One depth-2 fit through the general path: an explicit feature order per node (every
    feature, in order) searches the same splits as the depth-2 path, which it makes ineligible."""
    n_features = X.shape[1]
    feature, threshold, leaf = np.zeros((1, 3), np.int64), np.zeros((1, 3)), np.zeros((1, 4))
    every_feature = np.tile(np.arange(n_features), (3, 1))
    return fit_tree_kernel(
        X, y, np.empty(0), order, every_feature, n_features, 2, 1.0, feature, threshold, leaf, 0,
        np.empty(0),
    )  # fmt: skip


def _cartpole(max_bins: int, budget: int = 30_000) -> float:
    env = gym.make("CartPole-v1")
    agent = geql.make_agent(env, "booster", seed=1, max_bins=max_bins)
    steps = [0]

    def stop(record) -> bool:
        steps[0] += record.length
        return steps[0] < budget

    start = time.perf_counter()
    agent.learn(10**9, callback=stop)
    return time.perf_counter() - start


def _best(cases: dict[str, Callable[[], object]], rounds: int, repeat: int) -> dict[str, float]:
    best = {name: np.inf for name in cases}
    for _ in range(rounds):
        for name, case in cases.items():
            start = time.perf_counter()
            for _ in range(repeat):
                case()
            best[name] = min(best[name], (time.perf_counter() - start) / repeat)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=positive_int, default=30_000)
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--skip-cartpole", action="store_true")
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    out = table_json.Recorder(args.json, "benchmarks/bench_histogram.py")
    out("| case | time | / hist 1024 |")
    out("|---|---:|---:|")
    for n_features in (4, 127):
        cases = _tree_cases(args.rows, n_features)
        for case in cases.values():
            case()  # compile
        best = _best(cases, args.rounds, 3)
        reference = best["histogram, 1024 bins"]
        for name, seconds in best.items():
            label = f"one depth-2 tree, {args.rows} x {n_features}: {name}"
            out(f"| {label} | {seconds * 1e3:.2f} ms | {seconds / reference:.1f} |")
    if not args.skip_cartpole:
        _cartpole_rows(args.rounds, out)
    out.write()


def _cartpole_rows(rounds: int, out: table_json.Recorder) -> None:
    _cartpole(1024, 2000)  # compile
    _cartpole(0, 2000)
    runs = {
        f"max_bins {b}" if b else "exact splits": lambda b=b: _cartpole(b) for b in (0, 256, 1024)
    }
    best = {name: np.inf for name in runs}
    for _ in range(max(1, rounds - 1)):
        for name, run in runs.items():
            best[name] = min(best[name], run())
    reference = best["max_bins 1024"]
    for name, seconds in best.items():
        label = f"booster (geql preset), CartPole-v1 30,000 steps: {name}"
        out(f"| {label} | {seconds:.2f} s | {seconds / reference:.1f} |")


if __name__ == "__main__":
    main()
