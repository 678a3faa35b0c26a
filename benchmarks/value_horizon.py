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
limited by backups, not by data or the trees' fit. Two more columns: the greedy policy's
undiscounted return (mean ± standard error over seeds), and how far the model's ``max_a Q(s,
a)`` exceeds the discounted return that actually followed ``s`` over the last 30 states of the
episodes that terminated (not cut by the time limit): on CartPole a positive value there means
the model does not see the failure coming. The last column: the share of the greedy steps that
take each episode's most used action (mean over seeds; 1.00 is a policy of one action), and how
many seeds' greedy policies take one action at 99% or more of their steps (on Acrobot such a
policy never swings up).

    python benchmarks/value_horizon.py [--tasks cartpole,acrobot] [--budgets 30000,60000]
        [--seeds 3] [--settings '{"steps_per_tree": 17}']

Seeds 0.. train; the greedy episodes start from seed ``1000 + seed`` (as compare_sb3.py's).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.cli.types import json_object, positive_int
from geql.errors import ConfigError

TASKS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1"}
EPISODES = 10
TAIL = 30  # states before an episode's end whose beliefs are checked against what followed
ONE_ACTION = 0.99  # a greedy policy taking one action at this share of its steps or more


def budgets_type(text: str) -> list[int]:
    try:
        budgets = [int(b) for b in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"budgets must be integers, got {text!r}") from None
    if not budgets or any(b < 1 for b in budgets) or budgets != sorted(set(budgets)):
        raise argparse.ArgumentTypeError(f"budgets must increase and be >= 1, got {text!r}")
    return budgets


def believed_and_actual(agent, env: gym.Env, seed: int, gamma: float) -> dict[str, float]:
    """What the model believes against what its greedy policy earns, over fresh episodes.

    ``believed`` and ``actual``: mean ``max_a Q(s0, a)`` and mean discounted return from the
    start state; ``greedy``: the mean undiscounted return; ``before_end``: the mean of
    ``max_a Q(s, a)`` minus the discounted return that followed ``s``, over the last ``TAIL``
    states of every episode that terminated (not one cut by the time limit, whose return after
    the cut is unknown); NaN if none did. A positive ``before_end`` on CartPole means the model
    does not see the failure coming. ``top_share``: the mean share of an episode's steps that
    take its most used action.
    """
    believed, actual, greedy, before_end, top_share = [], [], [], [], []
    obs, _ = env.reset(seed=seed)
    for _ in range(EPISODES):
        values, rewards, actions, done, terminated = [], [], [], False, False
        while not done:
            q = agent.action_values(obs)
            values.append(float(np.max(q)))
            actions.append(int(np.argmax(q)))
            obs, reward, terminated, truncated, _ = env.step(actions[-1])
            rewards.append(float(reward))
            done = terminated or truncated
        top_share.append(np.bincount(actions).max() / len(actions))
        to_go = np.zeros(len(rewards))
        following = 0.0
        for t in range(len(rewards) - 1, -1, -1):
            following = rewards[t] + gamma * following
            to_go[t] = following
        believed.append(values[0])
        actual.append(float(to_go[0]))
        greedy.append(float(np.sum(rewards)))
        if terminated:
            before_end.extend(np.asarray(values[-TAIL:]) - to_go[-TAIL:])
        obs, _ = env.reset()
    return {
        "believed": float(np.mean(believed)),
        "actual": float(np.mean(actual)),
        "greedy": float(np.mean(greedy)),
        "before_end": float(np.mean(before_end)) if before_end else float("nan"),
        "top_share": float(np.mean(top_share)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--budgets", type=budgets_type, default=[30_000, 60_000])
    parser.add_argument("--seeds", type=positive_int, default=3)
    parser.add_argument("--settings", type=json_object, default={})
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    if not tasks or any(t not in TASKS for t in tasks):
        parser.error(f"unknown tasks in {args.tasks!r}; known: {list(TASKS)}")
    for task in tasks:  # a bad setting fails here, before any training
        try:
            geql.make_agent(gym.make(TASKS[task]), "booster", "uniform", seed=0, **args.settings)
        except ConfigError as error:
            parser.error(str(error))
    print(f"settings {args.settings or 'none (default preset)'}; seeds 0-{args.seeds - 1}")
    out = table_json.Recorder(args.json, "benchmarks/value_horizon.py")
    out(
        "| task | env steps | target refreshes | bound | max_a Q(s0, a) | greedy disc. return "
        f"| greedy return | Q - return, last {TAIL} steps | top action's share (one-action seeds) |"
    )
    out("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for task in tasks:
        rows: dict[int, list[dict[str, float]]] = {b: [] for b in args.budgets}
        for seed in range(args.seeds):
            env = gym.make(TASKS[task])
            agent = geql.make_agent(env, "booster", "uniform", seed=seed, **args.settings)
            gamma = agent.q_function.gamma
            probe = gym.make(TASKS[task])
            for budget in args.budgets:
                done = int(sum(agent.history_.lengths))
                if budget > done:
                    agent.learn(total_timesteps=budget - done)
                row = believed_and_actual(agent, probe, 1000 + seed, gamma)
                rows[budget].append(row | {"refreshes": agent.q_function.target_refreshes_})
        for budget, values in rows.items():
            mean = {key: _nanmean([v[key] for v in values]) for key in values[0]}
            bound = (1 - gamma ** (mean["refreshes"] + 1)) / (1 - gamma)
            before_end = "" if np.isnan(mean["before_end"]) else f"{mean['before_end']:+.1f}"
            greedy = f"{mean['greedy']:.1f}"
            if len(values) > 1:  # one seed has no standard error
                spread = np.std([v["greedy"] for v in values], ddof=1)
                greedy += f" ± {spread / np.sqrt(len(values)):.1f}"
            one_action = sum(v["top_share"] >= ONE_ACTION for v in values)
            out(
                f"| {TASKS[task]} | {budget:,} | {mean['refreshes']:.0f} | {bound:.1f} | "
                f"{mean['believed']:.1f} | {mean['actual']:.1f} | {greedy} | "
                f"{before_end} | {mean['top_share']:.2f} ({one_action} of {len(values)}) |",
                flush=True,
            )
    out.write()


def _nanmean(values: list[float]) -> float:
    """The mean of the values that are not NaN; NaN if none is."""
    finite = [v for v in values if not np.isnan(v)]
    return float(np.mean(finite)) if finite else float("nan")


if __name__ == "__main__":
    main()
