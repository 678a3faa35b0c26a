"""Quick start: GEQL learns Blackjack, is evaluated, saved, loaded and asked for actions.

Run ``python examples/blackjack_quickstart.py`` (a few seconds; ``--small`` for a smoke run).
The booster (GEQL) learns from whole hands under the default preset; its greedy policy is then
compared with a uniformly random one, and the saved agent, loaded back, acts
as the one that learned.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import geql


def main() -> None:
    """Learn, evaluate against random play, save, load and predict."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="a smoke run of a few hundred hands")
    parser.add_argument("--out", default="example-output", help="folder for blackjack.npz")
    args = parser.parse_args()
    hands = 300 if args.small else 5_000
    eval_hands = 200 if args.small else 5_000

    env = gym.make("geql/Blackjack-v0")
    agent = geql.make_agent(env, "booster", seed=0)  # exploration "uniform", preset "geql"
    returns = agent.learn(episodes=hands)
    print(f"learned from {len(returns)} hands; the last 100 averaged {returns[-100:].mean():+.3f}")

    greedy = geql.evaluate_greedy(agent, env, episodes=eval_hands, seed=1000)
    rng = np.random.default_rng(0)
    random_returns = []
    obs, _ = env.reset(seed=1000)  # the seed the greedy evaluation starts from
    while len(random_returns) < eval_hands:
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(int(rng.integers(2)))
            total, done = total + float(reward), terminated or truncated
        random_returns.append(total)
        obs, _ = env.reset()
    print(f"greedy policy over {eval_hands} hands: {greedy.mean():+.3f} per hand")
    print(f"random policy over {eval_hands} hands: {np.mean(random_returns):+.3f} per hand")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    agent.save(out / "blackjack.npz")  # .npz, no pickle
    same = geql.load(out / "blackjack.npz", env=env)
    obs, _ = env.reset(seed=1)
    action, _ = same.predict(obs)  # Stable-Baselines3's (action, state)
    assert action == agent.predict(obs)[0]
    print(f"hand {obs}: the loaded agent {'hits' if action == 1 else 'sticks'}")
    print(f"saved {out / 'blackjack.npz'}")


if __name__ == "__main__":
    main()
