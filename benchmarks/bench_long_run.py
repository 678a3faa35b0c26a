"""A long run under geql's default preset: the ensemble stays bounded and a greedy step stays cheap.

Trains the default booster on Blackjack for ``--episodes`` episodes (100,000 by default), then
prints the ensemble's size, the number of distillations, the greedy-step cost at the end, the
greedy policy's exact value, and, measured side by side in the same run, the greedy-step cost of
an uncapped ensemble of as many small trees as the run fitted (what Algorithm 1 would read at
every step).

    python benchmarks/bench_long_run.py [--episodes 100000]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import geql
from geql.cli.types import positive_int
from geql.envs.blackjack import policy_value
from geql.trees import TreeEnsemble


def step_cost(predict, x: np.ndarray, repeats: int = 20_000) -> float:
    """Best of five rounds of the mean time of ``predict(x)``, in microseconds."""
    best = float("inf")
    for _ in range(5):
        began = time.perf_counter()
        for _ in range(repeats):
            predict(x)
        best = min(best, (time.perf_counter() - began) / repeats * 1e6)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=100_000)
    args = parser.parse_args()
    agent = geql.make_agent(gym.make("geql/Blackjack-v0"), "booster", "uniform", seed=0)
    q = agent.q_function
    began = time.perf_counter()
    done = 0
    while done < args.episodes:
        chunk = min(10_000, args.episodes - done)
        agent.learn(chunk)
        done += chunk
        value = policy_value(agent.greedy_action)
        print(
            f"episodes {done:>7}  trees {q.n_trees:>6}  base {q.base_ is not None}  "
            f"{time.perf_counter() - began:7.1f} s  greedy value {value:.4f}",
            flush=True,
        )
    rounds = q.target.rounds
    x = np.array([15.0, 10.0, 0.0])
    capped = step_cost(q.values_row, x)
    # An uncapped ensemble of the same kind: every small tree the run fitted, none distilled.
    rng = np.random.default_rng(0)
    uncapped = TreeEnsemble(3, n_outputs=2, max_depth=2)
    for i in range(q.trees_fitted_):
        uncapped.add_tree(
            rng.integers(0, 3, 3), rng.normal(10, 5, 3), rng.normal(0, 0.01, 4), 1, i % 2
        )
    unbounded = step_cost(uncapped.predict_row, x, repeats=200)
    print(
        f"boosting rounds {rounds}; trees read per step: {q.n_trees} small + "
        f"{0 if q.base_ is None else q.base_.n_trees} distilled, against {uncapped.n_trees}"
    )
    print(
        f"greedy step: {capped:.1f} us capped, {unbounded:.1f} us uncapped "
        f"({unbounded / capped:.0f}x)"
    )


if __name__ == "__main__":
    main()
