"""Steps per second on the visual tasks: the bare env against the env with features and learning.

For each visual task it measures, interleaved in one run so that a loaded machine slows every row
alike, over episodes of random actions or of learning:

- ``env``: the bare env (render the frame, step the world), random actions;
- ``env + features (sift | orb)``: the same walk with the paper's visual features computed at
  every step (keypoints, 3x3 grid distances to a k = 10 codebook, occupancy, bias);
- ``booster-iauu learning (sift | orb)``: ``agent.learn`` with GEQL's booster under geql's
  default preset and IAUU exploration, everything included (features, exploration, the tree
  fit after each episode).

The visual system (codebook, state collapser) is fit once per task and detector before timing.
OpenCV and numba run on one thread, as in experiment workers. The target for a paper-scale
Hill Climbing run (10 configs x 10 trials x 100 episodes x 80 steps on two cores) is at least
150 learning steps per second per core. Usage:
``python benchmarks/bench_visual_learning.py [--episodes 3] [--tasks grid,hill] [--json PATH]``;
``--json`` (with one task, one table) also writes the table for docs/data/ (``table_json.py``).
"""

from __future__ import annotations

import argparse
import time

import cv2
import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.cli.types import positive_int
from geql.visual_system import fit_visual_system

TASKS = {"grid": "geql/VisualGridWorld-v0", "hill": "geql/VisualHillClimbing-v0"}
DETECTORS = ("sift", "orb")


def _walk(env: gym.Env, episodes: int, seed: int, featurize=None) -> int:
    """Random-action episodes; featurize every observation if asked. Returns the step count."""
    rng = np.random.default_rng(seed)
    steps = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        done = False
        while not done:
            if featurize is not None:
                featurize(obs)
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
            done = terminated or truncated
            steps += 1
    return steps


def _learning(env: gym.Env, system, episodes: int, seed: int) -> int:
    agent = geql.make_agent(env, "booster", "iauu", seed=seed, visual_system=system)
    agent.learn(episodes)
    return int(sum(agent.history_.lengths))


def measure(task: str, episodes: int, rounds: int) -> list[tuple[str, float]]:
    env = gym.make(TASKS[task])
    systems = {
        detector: fit_visual_system(env, detector=detector, seed=7) for detector in DETECTORS
    }
    cases = {"env": lambda seed: _walk(env, episodes, seed)}
    for detector, system in systems.items():
        featurize = system.featurizer
        cases[f"env + features ({detector})"] = lambda seed, f=featurize: _walk(
            env, episodes, seed, f
        )
    for detector, system in systems.items():
        cases[f"booster-iauu learning ({detector})"] = lambda seed, s=system: _learning(
            env, s, episodes, seed
        )
    best = {name: 0.0 for name in cases}
    for r in range(rounds):
        for name, case in cases.items():
            start = time.perf_counter()
            steps = case(100 * r + 1)
            best[name] = max(best[name], steps / (time.perf_counter() - start))
    env.close()
    return list(best.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=3)
    parser.add_argument("--rounds", type=positive_int, default=2)
    parser.add_argument("--tasks", default="grid,hill", help="comma-separated: grid, hill")
    table_json.add_option(parser)
    args = parser.parse_args()
    tasks = [t for t in args.tasks.split(",") if t]
    unknown = [t for t in tasks if t not in TASKS]
    if unknown or not tasks:
        parser.error(f"unknown tasks {unknown}; known: {list(TASKS)}")
    if args.json is not None and len(tasks) != 1:
        parser.error("--json writes one table: give one task (--tasks grid or --tasks hill)")
    table_json.check(parser, args.json)
    out = table_json.Recorder(args.json, "benchmarks/bench_visual_learning.py")
    cv2.setNumThreads(1)
    import numba

    numba.set_num_threads(1)
    for task in tasks:
        rows = measure(task, args.episodes, args.rounds)
        bare = rows[0][1]
        print(f"\n### {TASKS[task]} ({args.episodes} episodes per case, best of {args.rounds})\n")
        out("| what | steps/s | / bare env |")
        out("|---|---:|---:|")
        for name, rate in rows:
            out(f"| {name} | {rate:,.0f} | {rate / bare:.2f} |")
    out.write()


if __name__ == "__main__":
    main()
