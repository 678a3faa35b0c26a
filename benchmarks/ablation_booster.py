"""How the booster's choices change what it learns on Blackjack (and the linear baseline's window).

Prints, for each variant, the mean per-episode return over the run, +- 2 standard errors across
seeds, and the mean return of the greedy policy it ends with; all measured in one run with the
same seeds. The variants are the two ways the action can enter the weak regressor
(``action_encoding``) and the number of recent episodes each fit sees (``window``), each on top of
the ``paper`` preset (Algorithm 1's constants).

    python benchmarks/ablation_booster.py [--seeds 20] [--episodes 500]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import geql
from geql.evaluation import evaluate_greedy

VARIANTS = [
    ("booster", {"action_encoding": "per_action", "window": 1}),
    ("booster", {"action_encoding": "feature", "window": 1}),
    ("booster", {"action_encoding": "per_action", "window": 5}),
    ("booster", {"action_encoding": "per_action", "window": 20}),
    ("linear", {"window": 1}),
    ("linear", {"window": 5}),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--eval-hands", type=int, default=2000)
    args = parser.parse_args()
    print(f"Blackjack, {args.seeds} seeds x {args.episodes} episodes, epsilon-uniform exploration")
    print(f"{'approximator':<12} {'settings':<40} {'mean return':>18} {'greedy policy':>14}")
    for approximator, settings in VARIANTS:
        means, greedy = [], []
        for seed in range(args.seeds):
            env = gym.make("geql/Blackjack-v0")
            agent = geql.make_agent(
                env, approximator, "uniform", seed=seed, preset="paper", **settings
            )
            means.append(agent.learn(args.episodes).mean())
            greedy.append(
                evaluate_greedy(
                    agent, gym.make("geql/Blackjack-v0"), args.eval_hands, seed=10_000 + seed
                ).mean()
            )
        means_arr = np.array(means)
        band = 2 * means_arr.std(ddof=1) / np.sqrt(len(means_arr))
        text = ", ".join(f"{k}={v}" for k, v in settings.items())
        print(
            f"{approximator:<12} {text:<40} {means_arr.mean():>10.4f} +- {band:.4f} "
            f"{np.mean(greedy):>14.4f}"
        )


if __name__ == "__main__":
    main()
