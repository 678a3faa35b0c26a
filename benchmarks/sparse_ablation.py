"""Which setting stops geql's learned greedy policy from looping on a sparse-suite task.

On MiniGrid Empty-5x5 geql's defaults learn the shortest path and then lose it: the training
returns rise to the optimum and fall to 0, and the greedy policy stays on the spot until the
time limit (docs/benchmarks/sparse.md). This script trains the booster under the defaults and
under each variant of :data:`VARIANTS` (one setting changed, or another public preset) on one
task of :mod:`geql.envs.sparse_suite`, for the task's env-step budget, on each seed; then plays
each trained agent's greedy policy on ``--eval-episodes`` fresh episodes (seed ``1000 + seed``,
as benchmarks/sparse_suite.py) beside the uniform random policy on the same seeds. Columns: the
greedy return (mean over seeds of each seed's mean, ± the standard error over seeds), how many
seeds score below random play, and the mean training return over the first and the last fifth
of each run's episodes (a fall from one to the other is the collapse).

Returns do not depend on timing, so the (variant, seed) runs go to ``--workers`` processes.

    python benchmarks/sparse_ablation.py [--task minigrid-empty-5x5] [--exploration uniform]
        [--seeds 5] [--variants a,b] [--workers 2] [--eval-episodes 100] [--budget-scale 1.0]
        [--json PATH]
"""

from __future__ import annotations

import argparse
import multiprocessing
from typing import Any

import numpy as np
import table_json
from sparse_suite import EVAL_SEED, mean_se

import geql
from geql.cli.types import bounded_float, positive_int
from geql.envs.sparse_suite import TASKS, random_returns
from geql.evaluation import greedy_rollouts

# One change to the defaults each (make_agent keywords), named for what it tests.
VARIANTS: dict[str, dict[str, Any]] = {
    "defaults": {},
    # Overestimation through the max over seven actions, most of them no-ops here.
    "double_q=True": {"double_q": True},
    # Small action gaps: a no-op's value is gamma V(s), one per cent below the best one's.
    "persistent advantage learning 0.9": {
        "advantage_learning": 0.9,
        "persistent_advantage": True,
    },
    # The public preset for long runs: twice the rounds and persistent advantage learning.
    'preset="geql-long-run"': {"preset": "geql-long-run"},
    # Policy selection's 2,000-step window spans the whole good phase of 7-step episodes.
    "selection_steps=500": {"selection_steps": 500},
    # The L2 penalty shrinks leaves of few samples: the rare steps that leave a loop.
    "l2_regularization=0": {"l2_regularization": 0.0},
    # A no-op's value borrowed from the shared tree each round fits across actions (the paper's
    # encoding: every tree is one action's).
    'action_encoding="per_action"': {"action_encoding": "per_action"},
    # More exploration after the first rewards, so a loop is left more often.
    "epsilon_min=0.05": {"epsilon_min": 0.05},
}


def run_one(
    task_name: str, exploration: str, variant: str, seed: int, episodes: int, budget: int
) -> dict:
    """One seed of one variant: greedy and training returns."""
    task = {t.name: t for t in TASKS}[task_name]
    agent = geql.make_agent(task.make(), exploration=exploration, seed=seed, **VARIANTS[variant])
    agent.learn(total_timesteps=budget)
    greedy = greedy_rollouts(agent, task.make(), episodes, EVAL_SEED + seed).returns.mean()
    train = np.asarray(agent.history_.returns, dtype=np.float64)
    fifth = max(1, len(train) // 5)
    return {
        "variant": variant,
        "seed": seed,
        "greedy": float(greedy),
        "first": float(train[:fifth].mean()),
        "last": float(train[-fifth:].mean()),
    }


def _run(job: tuple) -> dict:
    return run_one(*job)


def cell(values: list[float]) -> str:
    return "{:.3f} ± {:.3f}".format(*mean_se(values))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = [t.name for t in TASKS]
    parser.add_argument("--task", choices=names, default="minigrid-empty-5x5")
    parser.add_argument("--exploration", choices=("uniform", "iauu"), default="uniform")
    parser.add_argument("--seeds", type=positive_int, default=5)
    parser.add_argument("--variants", default=None, help="comma-separated names (default: all)")
    parser.add_argument("--workers", type=positive_int, default=2)
    parser.add_argument("--eval-episodes", type=positive_int, default=100)
    parser.add_argument("--budget-scale", type=bounded_float(1e-4, 100.0), default=1.0)
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    variants = list(VARIANTS) if args.variants is None else args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; they are {list(VARIANTS)}")
    task = {t.name: t for t in TASKS}[args.task]
    if not task.available:
        parser.error(f"task {task.name} needs the {task.requires!r} package, not installed")

    seeds = range(args.seeds)
    budget = max(1, round(task.budget * args.budget_scale))
    random = [
        float(random_returns(task.make(), args.eval_episodes, EVAL_SEED + s)[0].mean())
        for s in seeds
    ]
    jobs = [
        (task.name, args.exploration, v, s, args.eval_episodes, budget)
        for v in variants
        for s in seeds
    ]
    rows: dict[str, list[dict]] = {v: [] for v in variants}
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for row in pool.imap_unordered(_run, jobs):
            rows[row["variant"]].append(row)
            print(f"{row['variant']} seed {row['seed']}: greedy {row['greedy']:.3f}, training "
                  f"{row['first']:.3f} -> {row['last']:.3f}", flush=True)  # fmt: skip

    out = table_json.Recorder(args.json, "benchmarks/sparse_ablation.py")
    out(f"\n{task.name}, {args.exploration} exploration, {budget:,} env steps, seeds "
        f"0-{args.seeds - 1}, {args.eval_episodes} greedy episodes each\n")  # fmt: skip
    out("| setting | greedy return | seeds below random | training return, first fifth "
        "| training return, last fifth |")  # fmt: skip
    out("|---|---:|---:|---:|---:|")
    out(f"| uniform random policy | {cell(random)} |  |  |  |")
    for v in variants:
        got = sorted(rows[v], key=lambda r: r["seed"])
        below = sum(r["greedy"] < random[r["seed"]] for r in got)
        greedy, first, last = (cell([r[k] for r in got]) for k in ("greedy", "first", "last"))
        out(f"| {v} | {greedy} | {below} of {len(got)} | {first} | {last} |")
    out.write()


if __name__ == "__main__":
    main()
