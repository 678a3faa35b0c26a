"""A Gymnasium env of your own, defined here, learned by GEQL.

Run ``python examples/custom_env.py`` (a few seconds; ``--small`` for a smoke run).
geql takes any Gymnasium env with a ``Discrete`` action space; its observations reach the
booster through the default featurizer, chosen by the observation space (a ``Box`` is
flattened). The env below is a slippery corridor: walk right to the door, paying a little for
every step, with a pit at the far left end.
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import geql


class Corridor(gym.Env):
    """A one-dimensional corridor with a door at the right end and a pit at the left.

    Action space: ``Discrete(3)``: 0 steps left, 1 stays, 2 steps right (0.05, with noise).
    Observation space: ``Box(0, 1, (2,))``: the position and the distance still to the door.
    Rewards: -0.01 per step; +1 for reaching the door (``x >= 0.95``), -1 for falling into the
    pit (``x <= 0``); either ends the episode.
    Starting state: a position drawn uniformly from ``[0.1, 0.5]``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)
        self.x = 0.0

    def _obs(self) -> np.ndarray:
        return np.array([self.x, 0.95 - min(self.x, 0.95)], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.x = float(self.np_random.uniform(0.1, 0.5))
        return self._obs(), {}

    def step(self, action: int):
        move = (int(action) - 1) * 0.05 + float(self.np_random.normal(0.0, 0.02))
        self.x = float(np.clip(self.x + move, 0.0, 1.0))
        if self.x >= 0.95:
            return self._obs(), 1.0, True, False, {}
        if self.x <= 0.0:
            return self._obs(), -1.0, True, False, {}
        return self._obs(), -0.01, False, False, {}


def rollouts(policy, env: gym.Env, episodes: int, seed: int) -> float:
    """The mean return of ``policy`` (observation -> action) over ``episodes`` episodes."""
    total = 0.0
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total, done = total + float(reward), terminated or truncated
        obs, _ = env.reset()
    return total / episodes


def main() -> None:
    """Learn the corridor and compare the greedy policy with two fixed ones."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="a smoke run of 60 episodes")
    args = parser.parse_args()
    episodes = 60 if args.small else 600

    def make() -> gym.Env:
        return gym.wrappers.TimeLimit(Corridor(), max_episode_steps=100)

    agent = geql.make_agent(make(), "booster", seed=0)
    agent.learn(episodes=episodes)
    print(f"learned from {episodes} episodes ({sum(agent.history_.lengths)} env steps)")
    rng = np.random.default_rng(0)
    for name, policy in (
        ("GEQL's greedy policy", lambda obs: agent.predict(obs)[0]),
        ("always right", lambda obs: 2),
        ("uniformly random", lambda obs: int(rng.integers(3))),
    ):
        print(f"{name:>22}: {rollouts(policy, make(), 200, seed=1):+.3f} per episode")


if __name__ == "__main__":
    main()
