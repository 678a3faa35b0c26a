"""How far ahead the booster's values see: the frozen target's refreshes against the true values.

Each refresh of the frozen target is one Bellman backup. From Q = 0, after ``k`` refreshes a
Q-function fit exactly to its targets (``r + gamma max_a' T(s', a')``, T the ``k``-th target) is
the ``(k + 1)``-step truncated value, so with rewards of size at most 1 its values stay within
``(1 - gamma**(k + 1)) / (1 - gamma)`` in size (the "bound" column): states whose outcome lies
more than ``k + 1`` steps ahead all look alike. For each task and budget of env steps this
trains the booster (default preset unless ``--settings``), then, over greedy episodes from
fresh start states, prints the mean of ``max_a Q(s0, a)`` (what the model believes), the greedy
policy's actual discounted return from ``s0`` (what it is worth, with the agent's gamma) and
the refreshes so far. A believed value at the bound, far from the actual one, says the run is
limited by backups, not by data or the trees' fit.

    python benchmarks/value_horizon.py [--tasks cartpole,acrobot] [--budgets 30000,60000]
        [--seeds 3] [--settings '{"steps_per_tree": 17}']

Seeds 0.. train; the greedy episodes start from seed ``1000 + seed`` (as compare_sb3.py's).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import geql
from geql.cli.types import positive_int
from geql.errors import ConfigError

TASKS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1"}
EPISODES = 10


def budgets_type(text: str) -> list[int]:
    try:
        budgets = [int(b) for b in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"budgets must be integers, got {text!r}") from None
    if not budgets or any(b < 1 for b in budgets) or budgets != sorted(set(budgets)):
        raise argparse.ArgumentTypeError(f"budgets must increase and be >= 1, got {text!r}")
    return budgets


def settings_type(text: str) -> dict:
    try:
        settings = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"settings must be a JSON object: {error}") from None
    if not isinstance(settings, dict):
        raise argparse.ArgumentTypeError(f"settings must be a JSON object, got {text!r}")
    return settings


def believed_and_actual(agent, env: gym.Env, seed: int, gamma: float) -> tuple[float, float]:
    """Mean ``max_a Q(s0, a)`` and mean discounted greedy return over fresh episodes."""
    believed, actual = [], []
    obs, _ = env.reset(seed=seed)
    for _ in range(EPISODES):
        believed.append(float(np.max(agent.action_values(obs))))
        total, discount, done = 0.0, 1.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.predict(obs))
            total += discount * float(reward)
            discount *= gamma
            done = terminated or truncated
        actual.append(total)
        obs, _ = env.reset()
    return float(np.mean(believed)), float(np.mean(actual))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--budgets", type=budgets_type, default=[30_000, 60_000])
    parser.add_argument("--seeds", type=positive_int, default=3)
    parser.add_argument("--settings", type=settings_type, default={})
    args = parser.parse_args()
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    if not tasks or any(t not in TASKS for t in tasks):
        parser.error(f"unknown tasks in {args.tasks!r}; known: {list(TASKS)}")
    for task in tasks:  # a bad setting fails here, before any training
        try:
            geql.make_agent(gym.make(TASKS[task]), "booster", "uniform", seed=0, **args.settings)
        except ConfigError as error:
            parser.error(str(error))
    print(f"settings {args.settings or 'none (default preset)'}; seeds 0-{args.seeds - 1}")
    print("| task | env steps | target refreshes | bound | max_a Q(s0, a) | greedy disc. return |")
    print("|---|---:|---:|---:|---:|---:|")
    for task in tasks:
        rows: dict[int, list[tuple[float, float, float]]] = {b: [] for b in args.budgets}
        for seed in range(args.seeds):
            env = gym.make(TASKS[task])
            agent = geql.make_agent(env, "booster", "uniform", seed=seed, **args.settings)
            gamma = agent.q_function.gamma
            probe = gym.make(TASKS[task])
            for budget in args.budgets:
                done = int(sum(agent.history_.lengths))
                if budget > done:
                    agent.learn(total_timesteps=budget - done)
                believed, actual = believed_and_actual(agent, probe, 1000 + seed, gamma)
                rows[budget].append((agent.q_function.target_refreshes_, believed, actual))
        for budget, values in rows.items():
            refreshes, believed, actual = np.mean(values, axis=0)
            bound = (1 - gamma ** (refreshes + 1)) / (1 - gamma)
            print(
                f"| {TASKS[task]} | {budget:,} | {refreshes:.0f} | {bound:.1f} | "
                f"{believed:.1f} | {actual:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
