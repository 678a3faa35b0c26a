"""geql against Stable-Baselines3 DQN and PPO, side by side on the same env-step budgets and seeds.

Methods: GEQL under geql's default preset, under its first defaults (``geql-v1``), under the
``geql-long-horizon`` and ``geql-long-run`` presets and under the ``paper`` preset (Algorithm 1
with the paper's constants), linear Q-learning (default preset),
SB3 DQN with RL Zoo's hyperparameters for the task (CartPole's for the tasks the Zoo does not
cover), SB3 PPO with its defaults and a PPO on NVIDIA's gradient-boosted-trees library GBRL with
the settings its authors publish (``gbrl ppo``, ``benchmarks/gbrl_ppo.py``: our implementation,
since theirs is not on PyPI), and ``uniform random``, no learning: the env stepped for the budget
with random actions, whose time is the floor under every method's. Every method trains on one
thread for the task's budget of env steps, then its greedy (deterministic) policy is evaluated
(the random one's played: a coin flip per decision). Printed per method: greedy return
(mean and standard error over seeds), training wall time, training CPU time (what the process
spent, all its threads, leaving out time spent waiting for a core while other jobs ran) and env
steps per second of wall time. Each method first runs once, untimed, for 2,048 steps, so no
seed's time includes loading numba's kernels or starting torch.

Tasks and budgets: CartPole-v1 and Acrobot-v1 (30,000 steps, greedy over 20 episodes),
Blackjack (700 steps, about 500 hands; the greedy policy's exact value), n-Chain (1,500 steps,
greedy over 20 episodes of 50 steps) and Visual Grid World with oracle cell features (8,000
steps, about 100 episodes; greedy over 3 episodes); on request, MinAtar's Breakout and Asterix
(``minatar-breakout``, ``minatar-asterix``: 50,000 steps, greedy over 10 episodes, every method
on the per-channel object coordinates; the ``minatar`` extra).

    pip install -e '.[compare]'
    python benchmarks/compare_sb3.py [--seeds 3] [--first-seed 0] [--tasks cartpole,acrobot]
        [--methods ...] [--settings '{"double_q": true}'] [--budget 60000] [--json PATH]

``--settings`` passes keyword arguments to every geql method (over its preset), so a variant of
the defaults is measured on exactly this protocol; ``--budget`` replaces every task's budget.

After the table, Welch's t-test over seeds of the first method listed against each other one.
``--json PATH`` also writes every row (with its per-seed returns) and every test to PATH: the
files under ``docs/data/compare_sb3/`` that ``scripts/docs_tables.py`` builds the docs' tables
from.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import geql
import geql.envs  # noqa: F401  (registers the geql/ ids)
from geql.atomic import atomic_write_bytes, check_output_path
from geql.cli.types import bounded_int, json_object, positive_int, step_count
from geql.envs.blackjack import policy_value
from geql.envs.minatar import coords_featurizer
from geql.errors import ConfigError, GeqlError
from geql.evaluation import MAX_EVAL_STEPS
from geql.experiments.stats import welch_test
from geql.featurizers import Featurizer, default_featurizer

# RL Zoo's DQN settings (hyperparams/dqn.yml) for CartPole-v1 and Acrobot-v1.
ZOO_DQN = {
    "CartPole-v1": dict(
        learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1000,
        gamma=0.99, target_update_interval=10, train_freq=256, gradient_steps=128,
        exploration_fraction=0.16, exploration_final_eps=0.04,
        policy_kwargs={"net_arch": [256, 256]},
    ),
    "Acrobot-v1": dict(
        learning_rate=6.3e-4, batch_size=128, buffer_size=50_000, learning_starts=0, gamma=0.99,
        target_update_interval=250, train_freq=4, gradient_steps=-1, exploration_fraction=0.12,
        exploration_final_eps=0.1, policy_kwargs={"net_arch": [256, 256]},
    ),
}  # fmt: skip


@dataclass
class Task:
    name: str
    make: Callable[[], gym.Env]
    budget: int
    eval_episodes: int
    zoo: str
    exact: Callable[[Callable[[Any], int]], float] | None = None
    featurizer: Callable[[gym.Env], Featurizer | None] = field(default=lambda env: None)
    settings: dict[str, Any] = field(default_factory=dict)  # geql's keywords over the preset


def _cell_featurizer(env: gym.Env) -> Featurizer:
    return Featurizer(lambda obs: np.array(env.unwrapped.cell, dtype=np.float64), 2, name="cell")


TASKS = {
    "cartpole": Task("CartPole-v1", lambda: gym.make("CartPole-v1"), 30_000, 20, "CartPole-v1"),
    "acrobot": Task("Acrobot-v1", lambda: gym.make("Acrobot-v1"), 30_000, 20, "Acrobot-v1"),
    "blackjack": Task(
        "Blackjack", lambda: gym.make("geql/Blackjack-v0"), 700, 0, "CartPole-v1", policy_value
    ),
    "nchain": Task(
        "n-Chain", lambda: gym.make("geql/NChain-v0", max_episode_steps=50), 1500, 20, "CartPole-v1"
    ),
    "visual-grid": Task(
        "Visual Grid World (oracle cell)",
        lambda: gym.make("geql/VisualGridWorld-v0"),
        8000,
        3,
        "CartPole-v1",
        featurizer=_cell_featurizer,
    ),
}


def _coords_featurizer(env: gym.Env) -> Featurizer:
    return coords_featurizer(env.observation_space)


# MinAtar (the minatar extra): the published -v0 setting; every method reads geql's default
# features there, the per-channel object coordinates. SB3's DQN on these runs through the
# minatar specs, on the frame, with MinAtar's own network and settings.
MINATAR_TASKS = {
    f"minatar-{game.lower()}": Task(
        f"MinAtar {game}",
        (lambda game=game: gym.make(f"MinAtar/{game}-v0")),
        50_000,
        10,
        "",
        featurizer=_coords_featurizer,
    )
    for game in ("Breakout", "Asterix")
}
DEFAULT_TASKS = list(TASKS)  # MinAtar's only when asked for
TASKS.update(MINATAR_TASKS)


class FeatureObservation(gym.ObservationWrapper):
    """An env's observations as the feature vector geql reads, so SB3 sees the same inputs."""

    def __init__(self, env: gym.Env, featurizer: Featurizer | None) -> None:
        super().__init__(env)
        self.featurizer = featurizer or default_featurizer(env.observation_space)
        n = self.featurizer.n_features
        self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        return np.asarray(self.featurizer(observation), dtype=np.float32)


def greedy_returns(policy: Callable[[Any], int], env: gym.Env, episodes: int, seed: int):
    """Mean return over ``episodes``; an episode stops at geql's evaluation cap of steps (MinAtar
    has no time limit, and a greedy policy may never lose)."""
    returns = []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        total, done, steps = 0.0, False, 0
        while not done and steps < MAX_EVAL_STEPS:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += float(reward)
            done = terminated or truncated
            steps += 1
        returns.append(total)
        obs, _ = env.reset()
    return float(np.mean(returns))


def _agent_for(task: Task, method: str, seed: int):
    """The geql method's agent for ``task`` (its preset, then ``task.settings``) and its env."""
    env = task.make()
    approximator = "linear" if method == "geql linear" else "booster"
    preset = {
        "geql paper preset": "paper",
        "geql-v1 preset": "geql-v1",
        "geql long-horizon preset": "geql-long-horizon",
        "geql long-run preset": "geql-long-run",
    }.get(method, "geql")
    agent = geql.make_agent(
        env, approximator, "uniform", seed=seed, preset=preset, featurizer=task.featurizer(env),
        **task.settings,
    )  # fmt: skip
    return agent, env


def train_geql(task: Task, method: str, seed: int):
    agent, env = _agent_for(task, method, seed)
    began, began_cpu = time.perf_counter(), time.process_time()
    agent.learn(total_timesteps=task.budget)  # to the end of the episode that reaches it
    wall, cpu = time.perf_counter() - began, time.process_time() - began_cpu
    return agent.greedy_action, env, wall, cpu, int(sum(agent.history_.lengths))


def train_sb3(task: Task, method: str, seed: int):
    import torch
    from stable_baselines3 import DQN, PPO

    torch.set_num_threads(1)
    base = task.make()
    env = FeatureObservation(base, task.featurizer(base))
    if method == "sb3 dqn":
        model = DQN("MlpPolicy", env, seed=seed, device="cpu", **ZOO_DQN[task.zoo])
    else:
        model = PPO("MlpPolicy", env, seed=seed, device="cpu")
    began, began_cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=task.budget)
    wall, cpu = time.perf_counter() - began, time.process_time() - began_cpu

    def policy(obs: Any) -> int:
        return int(model.predict(env.observation(obs), deterministic=True)[0])

    return policy, base, wall, cpu, task.budget


def train_gbrl_ppo(task: Task, method: str, seed: int):
    """Our PPO on GBRL's tree library (``gbrl_ppo.py``), with ``gbrl_sb3``'s published settings
    for the task (its PPO defaults where it publishes none)."""
    import torch
    from gbrl_ppo import DEFAULTS, GBRLPPO, PUBLISHED

    torch.set_num_threads(1)  # gbrl imports torch; its trees' own OpenMP: see gbrl_ppo.py

    def make() -> gym.Env:
        env = task.make()
        return FeatureObservation(env, task.featurizer(env))

    model = GBRLPPO(make, PUBLISHED.get(task.name, DEFAULTS), seed)
    began, began_cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=task.budget)
    wall, cpu = time.perf_counter() - began, time.process_time() - began_cpu
    base = task.make()
    env = FeatureObservation(base, task.featurizer(base))

    def policy(obs: Any) -> int:
        return model.predict(env.observation(obs))

    return policy, base, wall, cpu, model.steps


def train_random(task: Task, method: str, seed: int):
    """No learning: the task's env stepped for its budget with uniformly random actions.

    Its time is the floor under every method's (what the env alone costs, on the same loop of
    ``reset`` and ``step``), and its return the random policy's."""
    env = task.make()
    rng = np.random.default_rng(seed)
    n = int(env.action_space.n)
    began, began_cpu = time.perf_counter(), time.process_time()
    env.reset(seed=seed)
    for _ in range(task.budget):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(n)))
        if terminated or truncated:
            env.reset()
    wall, cpu = time.perf_counter() - began, time.process_time() - began_cpu

    def policy(obs: Any) -> int:
        return int(rng.integers(n))

    return policy, env, wall, cpu, task.budget


RANDOM_EXACT_EPISODES = 20_000  # an exact task's random policy, estimated (standard error ~0.007)

WARM_UP_STEPS = 2048  # past DQN's learning_starts and one PPO rollout: every code path runs

METHODS = {
    "geql default preset": train_geql,
    "geql-v1 preset": train_geql,
    "geql long-horizon preset": train_geql,
    "geql long-run preset": train_geql,
    "geql paper preset": train_geql,
    "geql linear": train_geql,
    "sb3 dqn": train_sb3,
    "sb3 ppo": train_sb3,
    "gbrl ppo": train_gbrl_ppo,
    "uniform random": train_random,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=3)
    parser.add_argument(
        "--first-seed", type=bounded_int(0, 2**31), default=0, help="seeds start here"
    )
    parser.add_argument(
        "--tasks", default=",".join(DEFAULT_TASKS), help=f"any of {', '.join(TASKS)}"
    )
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument(
        "--settings", type=json_object, default={}, help="keyword arguments for the geql methods"
    )
    parser.add_argument("--budget", type=step_count, help="env steps for every task")
    parser.add_argument(
        "--json",
        type=Path,
        metavar="PATH",
        help="also write the results (per-seed returns, times, tests) to PATH, for docs/data/",
    )
    args = parser.parse_args()
    if args.json is not None:
        try:
            check_output_path(args.json, "--json")
        except ConfigError as error:
            parser.error(str(error))
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for kind, names, known in (("tasks", tasks, TASKS), ("methods", methods, METHODS)):
        if any(n not in known for n in names):
            parser.error(
                f"unknown {kind} {[n for n in names if n not in known]}; known: {list(known)}"
            )
    if "sb3 dqn" in methods and any(t in MINATAR_TASKS for t in tasks):
        parser.error(
            "sb3 dqn on MinAtar runs through the minatar specs (MinAtar's network): "
            "geql run minatar-side-by-side --scale paper"
        )
    for game in ("Breakout", "Asterix"):
        if f"minatar-{game.lower()}" in tasks:
            try:
                geql.envs.register_on_demand(f"MinAtar/{game}-v0")
            except GeqlError as error:  # the extra is not installed
                parser.error(str(error))
    if any(m.startswith("sb3") for m in methods):
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            parser.error("the sb3 methods need the optional extra: pip install -e '.[compare]'")
    # Looked up, not imported: the library's OpenMP reads its thread count once, when it loads,
    # and gbrl_ppo.py loads it on one thread.
    if "gbrl ppo" in methods and importlib.util.find_spec("gbrl") is None:
        parser.error("gbrl ppo needs the optional extra: pip install -e '.[compare]'")
    geql_methods = [m for m in methods if METHODS[m] is train_geql]
    if args.settings and not geql_methods:
        parser.error("--settings applies to the geql methods, and none is listed")
    for key in tasks:  # a bad setting fails here, before any training
        for method in geql_methods:
            try:
                _agent_for(replace(TASKS[key], settings=args.settings), method, 0)
            except (ConfigError, TypeError) as error:
                parser.error(f"--settings for {method}: {error}")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    if args.settings:
        print(f"geql settings over each preset: {args.settings}")
    print(
        f"{args.seeds} seeds per method ({seeds[0]}-{seeds[-1]}); one thread; "
        "greedy return mean ± standard error"
    )
    print(
        "| task | method | greedy return | training wall time | training CPU time | env steps/s |"
    )
    print("|---|---|---:|---:|---:|---:|")
    scores_of: dict[str, dict[str, list[float]]] = {}
    records: list[dict[str, Any]] = []
    for key in tasks:
        task = replace(TASKS[key], settings=args.settings)
        if args.budget:
            task = replace(task, budget=args.budget)
        for method in methods:
            # Untimed: the first run in a process pays for loading numba's kernels or torch's
            # start-up, which would otherwise land on seed 0's wall time.
            METHODS[method](replace(task, budget=min(task.budget, WARM_UP_STEPS)), method, 0)
            scores, walls, cpus, rates = [], [], [], []
            scores_of.setdefault(task.name, {})[method] = scores
            for seed in seeds:
                policy, env, wall, cpu, steps = METHODS[method](task, method, seed)
                if METHODS[method] is train_random:  # a stochastic policy: played, not summed
                    episodes = task.eval_episodes or RANDOM_EXACT_EPISODES
                    scores.append(greedy_returns(policy, env, episodes, 1000 + seed))
                elif task.exact is not None:
                    scores.append(task.exact(policy))
                else:
                    scores.append(greedy_returns(policy, env, task.eval_episodes, 1000 + seed))
                walls.append(wall)
                cpus.append(cpu)
                rates.append(steps / wall)
            se = np.std(scores, ddof=1) / np.sqrt(len(scores)) if len(scores) > 1 else 0.0
            digits = 4 if task.exact is not None else 1
            print(
                f"| {task.name} | {method} | {np.mean(scores):.{digits}f} ± {se:.{digits}f} | "
                f"{np.mean(walls):.1f} s | {np.mean(cpus):.1f} s | {np.mean(rates):,.0f} |",
                flush=True,
            )
            records.append(
                {
                    "task": task.name,
                    "method": method,
                    "budget": task.budget,
                    "exact": task.exact is not None,
                    "seeds": [seeds[0], seeds[-1]],
                    "greedy_return": {"mean": float(np.mean(scores)), "stderr": float(se)},
                    "digits": digits,
                    "wall_s": float(np.mean(walls)),
                    "cpu_s": float(np.mean(cpus)),
                    "steps_per_s": float(np.mean(rates)),
                    "returns": [float(s) for s in scores],
                }
            )
    tests = print_tests(scores_of)
    if args.json is not None:
        result = {
            "script": "benchmarks/compare_sb3.py",
            "command": shlex.join(["python", "benchmarks/compare_sb3.py", *sys.argv[1:]]),
            "measured": time.strftime("%Y-%m-%d"),
            "provenance": f"written by the script (geql {geql.__version__})",
            "results": records,
            "tests": tests,
        }
        text = json.dumps(result, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
        atomic_write_bytes(args.json, text.encode())


def print_tests(scores_of: dict[str, dict[str, list[float]]]) -> list[dict[str, Any]]:
    """Welch's t-test of the first method listed against each other one, per task.

    With a few seeds and wide spreads a ranking in the table is often noise; the test says
    whether the seeds can tell the two apart (two-sided p-value; n/a under two seeds).
    """
    lines, tests = [], []
    for task, by_method in scores_of.items():
        names = list(by_method)
        for other in names[1:]:
            test = welch_test(np.array(by_method[names[0]]), np.array(by_method[other]))
            p = "n/a" if np.isnan(test.p) else f"{test.p:.3g}"
            tests.append(
                {
                    "task": task,
                    "a": names[0],
                    "b": other,
                    "difference": float(test.difference),
                    "p": None if np.isnan(test.p) else float(test.p),
                }
            )
            lines.append(
                f"{task}: {names[0]} {test.mean_a:.4g} vs {other} {test.mean_b:.4g}, "
                f"difference {test.difference:+.4g}, Welch p = {p}"
            )
    if lines:
        print("\nWelch's t-test over seeds, the first method listed against each other:")
        print("\n".join(lines))
    return tests


if __name__ == "__main__":
    main()
