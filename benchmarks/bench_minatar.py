"""geql's learning speed on MinAtar beside the env's own, on one thread.

For each MinAtar game (``MinAtar/<Game>-v0``): the env's own steps/s under random actions;
geql's learning steps/s with the ``geql`` preset on ``--featurizer`` (``minatar-flat``, the
10x10xC boolean frame flattened to 400 to 1,000 features, whose exact trees read boolean
features from their ones, :mod:`geql.trees._sparse`; or ``minatar-coords``, geql's default
featurizer on MinAtar), and with ``--dense`` the same run with every feature sorted as before
(the same model, bit for bit: ``FitRows.sparse_booleans = False``); the env's speed over geql's;
and the greedy step (``agent.predict`` of one observation) at the end of the run.

    python benchmarks/bench_minatar.py [--steps 20000] [--featurizer minatar-flat] [--dense]
        [--games breakout,...] [--json PATH]

Learning is timed after a short untimed run that compiles the kernels; the steps counted are the
env steps of the timed run (``learn`` ends at the end of the episode that reaches ``--steps``).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.approximators.booster.rows import FitRows

GAMES = {
    "asterix": "Asterix",
    "breakout": "Breakout",
    "freeway": "Freeway",
    "seaquest": "Seaquest",
    "space_invaders": "SpaceInvaders",
}


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def game_list(text: str) -> list[str]:
    games = [g.strip() for g in text.split(",") if g.strip()]
    unknown = sorted(set(games) - set(GAMES))
    if unknown or not games:
        raise argparse.ArgumentTypeError(f"games must be among {', '.join(GAMES)}")
    return games


def register() -> None:
    """The MinAtar ids, unless something registered them already (Gymnasium 1.x needs it)."""
    if "MinAtar/Breakout-v0" not in gym.registry:
        import minatar.gym

        minatar.gym.register_envs()


def env_speed(env_id: str, steps: int) -> float:
    """The env's steps/s under uniformly random actions."""
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    n = env.action_space.n
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(n)))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def learning_speed(
    env_id: str, steps: int, sparse: bool, featurizer: str = "minatar-flat"
) -> tuple[float, float]:
    """geql's learning steps/s with the preset and the greedy step's seconds at the end."""
    FitRows.sparse_booleans = sparse
    try:
        agent = geql.make_agent(gym.make(env_id), seed=0, featurizer=featurizer)
        agent.learn(total_timesteps=500)  # compiles the kernels (cached on disk after once)
        before = int(np.sum(agent.history_.lengths))
        start = time.perf_counter()
        agent.learn(total_timesteps=steps)
        seconds = time.perf_counter() - start
        done = int(np.sum(agent.history_.lengths)) - before
    finally:
        FitRows.sparse_booleans = True
    env = gym.make(env_id)
    obs, _ = env.reset(seed=1)
    repeat = 2000
    agent.predict(obs, deterministic=True)
    start = time.perf_counter()
    for _ in range(repeat):
        agent.predict(obs, deterministic=True)
    greedy = (time.perf_counter() - start) / repeat
    return done / seconds, greedy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=20_000, help="learning steps")
    parser.add_argument("--env-steps", type=positive_int, default=50_000)
    parser.add_argument("--dense", action="store_true", help="also time every feature sorted")
    parser.add_argument("--games", type=game_list, default=list(GAMES))
    parser.add_argument(
        "--featurizer", choices=("minatar-flat", "minatar-coords"), default="minatar-flat"
    )
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    register()
    out = table_json.Recorder(args.json, "benchmarks/bench_minatar.py")
    dense = " | dense: steps/s | sparse / dense" if args.dense else ""
    out(f"| game | env alone: steps/s | geql: steps/s | env / geql | greedy step{dense} |")
    out("|---|---:|---:|---:|---:|" + ("---:|---:|" if args.dense else ""))
    for game in args.games:
        env_id = f"MinAtar/{GAMES[game]}-v0"
        env_rate = env_speed(env_id, args.env_steps)
        rate, greedy = learning_speed(env_id, args.steps, True, args.featurizer)
        row = (
            f"| {GAMES[game]} | {env_rate:,.0f} | {rate:,.0f} | {env_rate / rate:.1f}x | "
            f"{greedy * 1e6:.1f} us |"
        )
        if args.dense:
            dense_rate, _ = learning_speed(env_id, args.steps, False, args.featurizer)
            row += f" {dense_rate:,.0f} | {rate / dense_rate:.1f}x |"
        out(row)
    out.write()


if __name__ == "__main__":
    main()
