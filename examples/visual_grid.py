"""Visual Grid World through the paper's visual featurizer: GEQL learning from pixels.

Run ``python examples/visual_grid.py`` (about a minute; ``--small`` for a smoke run). The agent
sees only 320 x 240 first-person frames. ``featurizer="visual"`` fits the paper's visual system
on random-play frames first (section 5.1: key points, a k-means codebook of their descriptors,
a 3 x 3 grid of codebook distances, plus the occupancy grid and a bias: 127 features), then the
booster learns on those features with IAUU exploration, as in the paper's figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

import geql


def main() -> None:
    """Fit the visual featurizer, learn from its features, evaluate and save."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="a smoke run of 3 episodes")
    parser.add_argument("--out", default="example-output", help="folder for visual-grid.npz")
    args = parser.parse_args()
    episodes, frames = (3, 100) if args.small else (100, 600)

    env = gym.make("geql/VisualGridWorld-v0")  # episodes of at most 80 steps
    agent = geql.make_agent(
        env,
        "booster",
        "iauu",
        seed=0,
        featurizer="visual",
        vision_frames=frames,  # random-play frames the codebook is fit on
        collapser_samples=frames,  # and the states IAUU's clusters are fit on
    )
    print(f"visual featurizer: {agent.featurizer.n_features} features per frame")
    returns = agent.learn(episodes=episodes)
    last = returns[-10:]
    print(f"learned {episodes} episodes; mean return of the last {len(last)}: {last.mean():.2f}")
    greedy = geql.evaluate_greedy(agent, gym.make("geql/VisualGridWorld-v0"), episodes=3, seed=1)
    best = env.unwrapped.optimal_return()
    print(f"greedy return over 3 episodes: {greedy.mean():.2f} (the optimum: {best:.2f})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    agent.save(out / "visual-grid.npz")  # the codebook is saved with the trees
    model = out / "visual-grid.npz"
    print(f"saved {model}; watch it: geql play visual-grid --agent {model} --record grid.gif")


if __name__ == "__main__":
    main()
