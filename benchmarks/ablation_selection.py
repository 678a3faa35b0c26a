"""The ablation behind policy selection: the final policy against the one selection keeps.

Every seed trains once, on the comparison's protocol (``benchmarks/compare_sb3.py``: the same
tasks, budgets, seeds and greedy evaluation), under each setting given; then the same agent is
evaluated twice: acting with its final model (``agent.use_policy("final")``) and with the policy
that policy selection kept (``"selected"``: the final model too when it kept none). Printed, one
Markdown row per task and setting: both greedy returns (mean ± standard error over seeds), on
how many seeds selection kept an earlier policy, and a paired t-test of the difference (the
same trained agents, so the pairing removes the spread between seeds).

    python benchmarks/ablation_selection.py [--seeds 10] [--first-seed 0]
        [--tasks cartpole,acrobot,blackjack,nchain] [--settings '[{}, {"steps_per_tree": 17}]']
        [--selection-steps 2000] [--selection-z 3] [--budget 60000]

Each setting is a JSON object of keyword arguments over the default preset (``"preset"`` names
another); ``selection_steps`` and ``selection_z`` are set from the flags unless it sets them.
``--budget`` replaces every task's env-step budget (a longer run, whose policy may have fallen).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import table_json  # noqa: E402
from compare_sb3 import TASKS, greedy_returns  # noqa: E402

import geql  # noqa: E402
from geql.cli.types import bounded_int, positive_int, step_count  # noqa: E402
from geql.errors import ConfigError  # noqa: E402


def _settings_list(text: str) -> list[dict[str, Any]]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"--settings is not JSON: {error}") from None
    if isinstance(value, dict):
        value = [value]
    if not (isinstance(value, list) and value and all(isinstance(v, dict) for v in value)):
        raise argparse.ArgumentTypeError(
            f"--settings takes a JSON object or a non-empty list of objects, got {text!r}"
        )
    return value


def _score(task, agent, env, seed: int) -> float:
    if task.exact is not None:
        return float(task.exact(agent.greedy_action))
    return greedy_returns(agent.greedy_action, env, task.eval_episodes, 1000 + seed)


def run_row(key: str, settings: dict[str, Any], seeds: range, budget: int | None = None) -> str:
    """One row: ``settings`` on task ``key``, final against selected, over ``seeds`` (the task's
    budget of env steps, or ``budget``)."""
    task = replace(TASKS[key], settings=settings)
    if budget:
        task = replace(task, budget=budget)
    finals, selected, kept = [], [], 0
    for seed in seeds:
        agent, env = _agent(task, settings, seed)
        agent.learn(total_timesteps=task.budget)
        kept += agent.selected_policy_ is not None
        agent.use_policy("final")
        finals.append(_score(task, agent, env, seed))
        agent.use_policy("selected")
        selected.append(_score(task, agent, env, seed))  # reset with the same seed
    final, chosen = np.asarray(finals), np.asarray(selected)
    digits = 4 if task.exact is not None else 1

    def cell(values: np.ndarray) -> str:
        se = values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0.0
        return f"{values.mean():.{digits}f} ± {se:.{digits}f}"

    difference = chosen - final
    p = "n/a"
    if len(difference) > 1 and np.any(difference != difference[0]):
        p = f"{stats.ttest_rel(chosen, final).pvalue:.2g}"
    shown = {k: v for k, v in settings.items() if not k.startswith("selection_")}
    label = json.dumps(shown) if shown else "defaults"
    return (
        f"| {task.name} | {label} | {cell(final)} | {cell(chosen)} | {kept} of {len(seeds)} | "
        f"{difference.mean():+.{digits}f} | {p} |"
    )


def _agent(task, settings: dict[str, Any], seed: int):
    """The booster with epsilon-uniform exploration, as the comparison's geql methods."""
    env = task.make()
    agent = geql.make_agent(env, "booster", "uniform", seed=seed, featurizer=task.featurizer(env),
                            **settings)  # fmt: skip
    return agent, env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=bounded_int(0, 2**31), default=0)
    parser.add_argument("--tasks", default="cartpole,acrobot,blackjack,nchain")
    parser.add_argument("--settings", type=_settings_list, default=[{}])
    parser.add_argument("--selection-steps", type=positive_int, default=2000)
    parser.add_argument("--selection-z", type=float, default=3.0)
    parser.add_argument("--budget", type=step_count, help="env steps for every task")
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    unknown = [t for t in tasks if t not in TASKS]
    if unknown or not tasks:
        parser.error(f"unknown tasks {unknown}; known: {list(TASKS)}")
    if not 0 <= args.selection_z <= 100:
        parser.error(f"--selection-z must be in [0, 100], got {args.selection_z}")
    rows = []
    for settings in args.settings:
        full = {"selection_steps": args.selection_steps, "selection_z": args.selection_z}
        rows.append(full | settings)
        try:  # a bad setting fails here, before any training
            _agent(TASKS[tasks[0]], full | settings, 0)
        except (ConfigError, TypeError) as error:
            parser.error(f"--settings {json.dumps(settings)}: {error}")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(
        (f"{args.budget} env steps per task; " if args.budget else "")
        + f"seeds {seeds[0]}-{seeds[-1]}; windows of {args.selection_steps} env steps, "
        f"z = {args.selection_z}; greedy return mean ± standard error; paired t-test"
    )
    out = table_json.Recorder(args.json, "benchmarks/ablation_selection.py")
    out("| task | setting | final policy | selected policy | kept an earlier one | "
          "difference | paired p |")  # fmt: skip
    out("|---|---|---:|---:|---:|---:|---:|")
    for key in tasks:
        for settings in rows:
            out(run_row(key, settings, seeds, args.budget), flush=True)
    out.write()


if __name__ == "__main__":
    main()
