"""Regenerate the README's gallery: learned GEQL policies beside random ones on both visual tasks.

    python docs/images/make_gallery.py [--episodes 100]

For each visual task it trains GEQL (booster, IAUU, geql's default preset) on the paper's visual
features for ``--episodes`` episodes (Visual Hill Climbing with ORB key points, as its spec),
saves the agent to a temporary file, and records one episode of its greedy policy and one of a
uniformly random policy with ``geql play`` (same reset seed; recorded at half size), each with
its top-down map:
``docs/images/gallery/<task>_{learned,random}.gif`` and ``..._map.png``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import gymnasium as gym

import geql
from geql.cli import main as geql_main
from geql.cli.types import positive_int

OUT = Path(__file__).resolve().parent / "gallery"
TASKS = {
    # SIFT, as the gallery was recorded (and as the visual-grid spec runs); ORB is the default.
    "visual_grid": ("visual-grid", "geql/VisualGridWorld-v0", {"vision_detector": "sift"}),
    "hill_climbing": ("hill-climbing", "geql/VisualHillClimbing-v0", {"vision_detector": "orb"}),
}
SEED = 3


def train(env_id: str, episodes: int, options: dict, path: Path) -> float:
    """Train booster-iauu on the visual features; save it; return its last-10 mean return."""
    agent = geql.make_agent(
        gym.make(env_id), "booster", "iauu", seed=0, featurizer="visual", **options
    )
    returns = agent.learn(episodes, progress_bar=True)
    agent.save(path)
    return float(returns[-10:].mean())


def record(task: str, short: str, agent: str, name: str) -> None:
    code = geql_main(
        [
            "play", short, "--agent", agent, "--episodes", "1", "--seed", str(SEED),
            "--record", str(OUT / f"{task}_{name}.gif"), "--fps", "8", "--video-scale", "0.5",
            "--map", str(OUT / f"{task}_{name}_map.png"),
        ]
    )  # fmt: skip
    if code != 0:
        raise SystemExit(code)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=100)
    args = parser.parse_args()
    OUT.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        for task, (short, env_id, options) in TASKS.items():
            model = Path(folder) / f"{task}.npz"
            last = train(env_id, args.episodes, options, model)
            print(f"{task}: trained {args.episodes} episodes, last 10 mean return {last:.2f}")
            record(task, short, str(model), "learned")
            record(task, short, "random", "random")


if __name__ == "__main__":
    main()
