"""Why Algorithm 1 fails Visual Grid World and what geql's defaults change: one setting at a time.

Every variant learns Visual Grid World with the booster and IAUU for ``--episodes`` episodes per
seed, on the paper's visual features from one shared visual system per seed (fit as the paper
did: every 20th of 600 random-play frames for the codebook and the collapser). Each row is the
``paper`` or the ``geql`` preset with one setting changed; the codebook rows change the visual
system instead. Printed per variant, as means over seeds with standard errors: the mean training
return, the mean of the last 10 episodes, and the return of the greedy policy after the run (one
episode, as the paper evaluated it; the optimum is -32.39). Measured side by side in one run.
The reward-scale rows learn from rewards times 0.01 and report the returns unscaled; feature
scaling needs no row: a tree splits on thresholds, so any increasing rescaling of a feature
leaves every tree's partition unchanged, and IAUU's collapser standardizes its features.

    python benchmarks/ablation_visual_grid.py [--seeds 3] [--episodes 100] [--variants ...]
        [--json PATH]

``--json PATH`` also writes the table for docs/data/ (``table_json.py``).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.cli.types import positive_int
from geql.evaluation import evaluate_greedy
from geql.visual_system import fit_visual_system

# name -> (make_agent settings, visual system options)
VARIANTS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "paper": ({"preset": "paper"}, {}),
    "paper with alpha0 0.5": ({"preset": "paper", "alpha0": 0.5}, {}),
    "paper with a constant step 0.1": ({"preset": "paper", "alpha0": 0.1, "alpha_decay": 0.0}, {}),
    "paper with the latest 30000 transitions": (
        {"preset": "paper", "min_transitions": 30_000},
        {},
    ),
    "paper with a round per 50 steps": ({"preset": "paper", "steps_per_tree": 50}, {}),
    "geql": ({"preset": "geql"}, {}),
    "geql-v1": ({"preset": "geql-v1"}, {}),
    "geql-v1 with alpha 0.15/(1+0.04t)": (
        {"preset": "geql-v1", "alpha0": 0.15, "alpha_decay": 0.04},
        {},
    ),
    "geql-v1 with last episode only": ({"preset": "geql-v1", "min_transitions": 0}, {}),
    "geql-v1 with one round per episode": ({"preset": "geql-v1", "steps_per_tree": 0}, {}),
    "geql-v1 with per-action trees only": (
        {"preset": "geql-v1", "action_encoding": "per_action"},
        {},
    ),
    "geql-v1 with gamma 0.95": ({"preset": "geql-v1", "gamma": 0.95}, {}),
    "geql-v1 with codebook k = 5": ({"preset": "geql-v1"}, {"n_keypoint_clusters": 5}),
    "geql-v1 with codebook k = 20": ({"preset": "geql-v1"}, {"n_keypoint_clusters": 20}),
    "geql-v1 with ORB key points": ({"preset": "geql-v1"}, {"detector": "orb"}),
    "geql-v1 with the action as a one-hot feature": (
        {"preset": "geql-v1", "action_encoding": "feature"},
        {},
    ),
    "paper with rewards x 0.01": ({"preset": "paper"}, {}),
    "geql-v1 with rewards x 0.01": ({"preset": "geql-v1"}, {}),
}
# Variants that learn from scaled rewards (the returns are reported unscaled).
REWARD_SCALES = {"paper with rewards x 0.01": 0.01, "geql-v1 with rewards x 0.01": 0.01}


def _mean_se(values: list[float]) -> str:
    array = np.asarray(values, dtype=np.float64)
    se = array.std(ddof=1) / np.sqrt(len(array)) if len(array) > 1 else 0.0
    return f"{array.mean():7.1f} ± {se:5.1f}"


def run_variant(name: str, seeds: int, episodes: int) -> str:
    settings, vision = VARIANTS[name]
    began = time.perf_counter()
    means, lasts, greedies = [], [], []
    scale = REWARD_SCALES.get(name, 1.0)
    for seed in range(seeds):
        env = gym.make("geql/VisualGridWorld-v0")
        system = fit_visual_system(env, np.random.SeedSequence(seed, spawn_key=(1,)), **vision)
        if scale != 1.0:
            env = gym.wrappers.TransformReward(env, lambda r: scale * r)
        agent = geql.make_agent(env, "booster", "iauu", seed=seed, visual_system=system, **settings)
        returns = agent.learn(episodes) / scale
        means.append(returns.mean())
        lasts.append(returns[-10:].mean())
        greedies.append(evaluate_greedy(agent, gym.make("geql/VisualGridWorld-v0"), 1, seed)[0])
    seconds = time.perf_counter() - began
    return (
        f"| {name} | {_mean_se(means)} | {_mean_se(lasts)} | {_mean_se(greedies)} "
        f"| {seconds:.0f} s |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=3)
    parser.add_argument("--episodes", type=positive_int, default=100)
    parser.add_argument(
        "--variants", default=",".join(VARIANTS), help="comma-separated names (default: all)"
    )
    table_json.add_option(parser)
    args = parser.parse_args(argv)
    table_json.check(parser, args.json)
    chosen = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = sorted(set(chosen) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {list(VARIANTS)}")
    out = table_json.Recorder(args.json, "benchmarks/ablation_visual_grid.py")
    out(f"Visual Grid World, booster + IAUU, {args.seeds} seeds x {args.episodes} episodes")
    out("| variant | mean return | last 10 episodes | greedy after the run | time |")
    out("|---|---:|---:|---:|---:|")
    for name in chosen:
        out(run_variant(name, args.seeds, args.episodes), flush=True)
    out.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
