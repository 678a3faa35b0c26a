"""The ablation behind ``segment_steps``: how an episode without an end is learned.

``CliffWalking-v1`` has no time limit: an episode lasts until the agent finds the goal, and
before it has learned to, the first episode can run for tens of thousands of steps. The
Q-learning loop updates Q after every ``segment_steps`` steps of such an episode as well as at
its end (0: at its end only, as Algorithm 1 does with its bounded episodes). For each segment
length this trains the default booster (and, for reference, the tabular learner) for a budget
of env steps on each seed, then plays its greedy policy (``evaluate_greedy``, which cuts a
greedy episode that never ends at ``--max-eval-steps``), and prints one Markdown row per
setting: the greedy return (mean ± standard error over seeds), how many seeds' greedy policies
reach the goal, the episodes trained and the training CPU time per seed.

    python benchmarks/ablation_segments.py [--seeds 5] [--budget 20000] [--segments 500,1000,...]

Every episode of the paper's tasks (and of CartPole, Acrobot and Blackjack) is shorter than
1,000 steps, so there no choice here changes a result.
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.cli.types import positive_int
from geql.evaluation import evaluate_greedy

ENV_ID = "CliffWalking-v1"


def _segments(text: str) -> list[int]:
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--segments takes comma-separated integers, got {text!r}"
        ) from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"--segments must be integers >= 0, got {text!r}")
    return values


def run_row(method: str, segment: int, seeds: int, budget: int, max_eval_steps: int) -> str:
    """One table row: ``method`` with ``segment_steps=segment`` on ``seeds`` seeds."""
    greedy, reached, episodes, cpu = [], 0, [], []
    for seed in range(seeds):
        agent = geql.make_agent(gym.make(ENV_ID), method, seed=seed, segment_steps=segment)
        began = time.process_time()
        agent.learn(total_timesteps=budget)
        cpu.append(time.process_time() - began)
        episodes.append(agent.episodes_done_)
        value = float(
            evaluate_greedy(agent, gym.make(ENV_ID), 1, 1000 + seed, max_eval_steps)[0]
        )  # CliffWalking is deterministic: one greedy episode is its return
        greedy.append(value)
        reached += value > -max_eval_steps
    array = np.asarray(greedy)
    se = array.std(ddof=1) / np.sqrt(len(array)) if len(array) > 1 else 0.0
    label = f"booster, `segment_steps={segment}`"
    if method == "tabular":
        label = "tabular Q-learning (it learns at every step)"
    row = (
        f"| {label} | {array.mean():.1f} ± {se:.1f} | {reached} of {seeds} | "
        f"{np.mean(episodes):.0f} | {np.mean(cpu):.1f} s |"
    )
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=5)
    parser.add_argument("--budget", type=positive_int, default=20_000, help="env steps per seed")
    parser.add_argument("--segments", type=_segments, default=[500, 1000, 3000, 10_000])
    parser.add_argument(
        "--max-eval-steps", type=positive_int, default=10_000, help="where a greedy episode is cut"
    )
    parser.add_argument("--no-tabular", action="store_true", help="leave out the tabular row")
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    out = table_json.Recorder(args.json, "benchmarks/ablation_segments.py")
    print(f"{ENV_ID}, {args.budget} env steps per seed, seeds 0-{args.seeds - 1}; optimum -13")
    print()
    out("| setting | greedy return | seeds reaching the goal | episodes | training CPU |")
    out("|---|---:|---:|---:|---:|")
    rows = [("booster", segment) for segment in args.segments]
    if not args.no_tabular:
        rows.append(("tabular", args.segments[0]))
    for method, segment in rows:
        out(run_row(method, segment, args.seeds, args.budget, args.max_eval_steps), flush=True)
    out.write()


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
