"""geql's defaults against the uniform random policy on the sparse-reward suite.

For every task of :mod:`geql.envs.sparse_suite` whose package is installed (or those named by
``--tasks``), and every seed, this trains the booster under the default preset with ``uniform``
and with ``iauu`` exploration for the task's env-step budget (times ``--budget-scale``), then
plays its greedy policy (``predict``'s) on ``--eval-episodes`` fresh episodes (seed
``1000 + seed``), beside the uniform random policy on the same episodes' seed. It also plays the
same trained agents with exact ties sent to the lowest action index, as geql's greedy policy
broke them before (the columns "ties to 0"). The table gives each column's mean over seeds of
the per-seed mean return, ± the standard error over seeds; then it names every config whose
mean is below random's, and says whether by more than two standard errors of the difference.

    python benchmarks/sparse_suite.py [--seeds 10] [--first-seed 0] [--tasks a,b]
        [--budget-scale 1.0] [--eval-episodes 100] [--json PATH]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import table_json

import geql
from geql.cli.types import bounded_float, bounded_int, positive_int
from geql.envs.sparse_suite import TASKS, SparseTask, available_tasks, random_returns
from geql.evaluation import greedy_rollouts

EXPLORATIONS = ("uniform", "iauu")
EVAL_SEED = 1000  # evaluation episodes' seed: EVAL_SEED + seed, which training never saw


class TiesToFirst:
    """An agent's greedy policy with exact ties to the lowest index: geql's before the fix."""

    def __init__(self, agent: geql.Agent) -> None:
        self.agent = agent

    def predict(self, obs: object) -> int:
        return int(np.argmax(self.agent._action_values(obs)))


def run_task(task: SparseTask, seed: int, scale: float, episodes: int) -> dict[str, float]:
    """One seed of one task: each column's mean return over the evaluation episodes."""
    out = {"random": float(random_returns(task.make(), episodes, EVAL_SEED + seed)[0].mean())}
    budget = max(1, round(task.budget * scale))
    for exploration in EXPLORATIONS:
        agent = geql.make_agent(task.make(), exploration=exploration, seed=seed)
        agent.learn(total_timesteps=budget)
        for name, policy in ((exploration, agent), (f"{exploration}-ties", TiesToFirst(agent))):
            rollouts = greedy_rollouts(policy, task.make(), episodes, EVAL_SEED + seed)
            out[name] = float(rollouts.returns.mean())
    return out


def mean_se(values: list[float]) -> tuple[float, float]:
    """The mean and its standard error (0 for one value)."""
    se = float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
    return float(np.mean(values)), se


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=bounded_int(0, 2**31), default=0)
    parser.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    parser.add_argument("--budget-scale", type=bounded_float(1e-4, 100.0), default=1.0)
    parser.add_argument("--eval-episodes", type=positive_int, default=100)
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    names = {t.name: t for t in TASKS}
    if args.tasks is None:
        tasks = list(available_tasks())
    else:
        unknown = [n for n in args.tasks.split(",") if n not in names]
        if unknown:
            parser.error(f"unknown tasks {unknown}; the suite's are {list(names)}")
        tasks = [names[n] for n in args.tasks.split(",")]
        missing = [t.name for t in tasks if not t.available]
        if missing:
            parser.error(f"tasks {missing} need a package that is not installed (see --help)")
    skipped = [t.name for t in TASKS if t not in tasks and not t.available]
    if skipped:
        print(f"skipped (package not installed): {', '.join(skipped)}")

    columns = ("random", *EXPLORATIONS, *(f"{e}-ties" for e in EXPLORATIONS))
    results: dict[str, dict[str, list[float]]] = {}
    for task in tasks:
        results[task.name] = {c: [] for c in columns}
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            began = time.perf_counter()
            row = run_task(task, seed, args.budget_scale, args.eval_episodes)
            for c in columns:
                results[task.name][c].append(row[c])
            shown = ", ".join(f"{c} {row[c]:.3f}" for c in columns)
            print(f"{task.name} seed {seed}: {shown} ({time.perf_counter() - began:.0f} s)",
                  flush=True)  # fmt: skip

    out = table_json.Recorder(args.json, "benchmarks/sparse_suite.py")
    out("| task | budget (env steps) | random | booster-uniform | booster-iauu "
        "| booster-uniform, ties to 0 | booster-iauu, ties to 0 |")  # fmt: skip
    out("|---|---:|---:|---:|---:|---:|---:|")
    losses = []
    for task in tasks:
        stats = {c: mean_se(results[task.name][c]) for c in columns}
        cells = " | ".join(f"{m:.3f} ± {s:.3f}" for m, s in stats.values())
        budget = max(1, round(task.budget * args.budget_scale))
        out(f"| {task.name} | {budget:,} | {cells} |")
        r_mean, r_se = stats["random"]
        for c in columns[1:]:
            m, s = stats[c]
            if m < r_mean:
                margin = 2 * np.hypot(s, r_se)
                how = "by more than" if r_mean - m > margin else "within"
                losses.append(f"{task.name}: {c} {m:.3f} < random {r_mean:.3f} ({how} 2 s.e.)")
    print(f"\nseeds {args.first_seed}-{args.first_seed + args.seeds - 1}, "
          f"{args.eval_episodes} greedy episodes each")  # fmt: skip
    print("\n".join(["configs below random:", *losses]) if losses else "no config below random")
    out.write()


if __name__ == "__main__":
    main()
