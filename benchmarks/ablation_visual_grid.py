"""What limits GEQL on Visual Grid World: the features or the step size?

Runs booster + IAUU for 100 episodes per seed with (a) the paper's visual features (keypoint
grid distances + occupancy) and (b) an oracle featurizer that reads the agent's cell (x, y), each
at the paper's alpha_0 = 0.15 and at a larger alpha_0 (the ``paper`` preset otherwise), side by
side in one run. Prints the mean
return over the run and over the last 10 episodes, and the return of the greedy policy it ends
with (the optimal return is -32.39).

    python benchmarks/ablation_visual_grid.py [--seeds 3] [--episodes 100]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import geql
from geql.evaluation import evaluate_greedy
from geql.featurizers import Featurizer


def cell_featurizer(env: gym.Env) -> Featurizer:
    """The agent's grid cell as two features: what perfect vision would report."""
    return Featurizer(lambda obs: np.array(env.unwrapped.cell, dtype=np.float64), 2, name="cell")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    print(f"Visual Grid World, booster + IAUU, {args.seeds} seeds x {args.episodes} episodes")
    print(f"{'features':<10} {'alpha0':>7} {'mean return':>12} {'last 10':>9} {'greedy':>9}")
    for features in ("visual", "cell"):
        for alpha0 in (0.15, 0.5):
            rows = []
            for seed in range(args.seeds):
                env = gym.make("geql/VisualGridWorld-v0")
                featurizer = "visual" if features == "visual" else cell_featurizer(env)
                agent = geql.make_agent(
                    env,
                    "booster",
                    "iauu",
                    seed=seed,
                    featurizer=featurizer,
                    preset="paper",
                    alpha0=alpha0,
                    collapser_samples=500,
                )
                returns = agent.learn(args.episodes)
                greedy = evaluate_greedy(agent, env, 1, seed=seed)[0]
                rows.append((returns.mean(), returns[-10:].mean(), greedy))
            mean, last, greedy = np.mean(rows, axis=0)
            print(
                f"{features:<10} {alpha0:>7.2f} {mean:>12.1f} {last:>9.1f} {greedy:>9.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
