"""A suite of sparse-reward discrete tasks: where geql's defaults must not lose to random play.

"Sparse" here means that the reward is zero almost everywhere: under the uniform random policy,
at most :data:`SPARSE_FRACTION` of the steps pay a nonzero reward (:func:`nonzero_fraction`
measures it, and ``tests/test_sparse_suite.py`` checks every task against it). On such a task an
agent that has not yet seen a reward has a flat Q, and whatever it does with that flat Q decides
whether it does better than random play or worse: a greedy choice that always takes action 0
walks into a wall for ever, where the random policy sometimes stumbles on the goal.

Each :class:`SparseTask` names a Gymnasium id, its keyword arguments, an env-step budget for
learning, the featurizer (the default one of its observation space, after the suite's wrapper)
and why it is in the suite. Left out, and why: ``CliffWalking-v1`` and ``Taxi-v3`` pay -1 per
step (dense); ``MountainCar-v0`` pays -1 per step, so every policy that never reaches the flag
scores the same -200 as random play and it cannot show a loss to random; geql's own n-Chain pays
its small reward on every return to the start (dense under random play); ``Blackjack-v1`` pays
+-1 at the end of almost every hand.

The MiniGrid tasks need the ``minigrid`` package (the ``minigrid`` extra); without it
:func:`available_tasks` leaves them out. They are played through :class:`MiniGridState`, a
fully observed, Markov view of the grid, which needs nothing from ``minigrid`` but its env.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

# At most this share of a random policy's steps pays a nonzero reward on a suite task.
SPARSE_FRACTION = 0.01


class MiniGridState(gym.ObservationWrapper):
    """A MiniGrid env observed as its full state: agent column, row, direction, then the grid.

    MiniGrid's own observation is a partial, egocentric 7x7 view with a mission string, which no
    default featurizer reads. This view is Markov: the agent's position and heading, whether it
    carries something, and the encoded grid (object, colour and state of every cell, so an
    opened door and a picked-up key show). As ``minigrid.wrappers.FullyObsWrapper`` does, it
    reads the env's ``grid``, ``agent_pos``, ``agent_dir`` and ``carrying`` attributes.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        base = env.unwrapped
        size = 4 + base.width * base.height * 3
        high = max(base.width, base.height, 255)
        self.observation_space = spaces.Box(0, high, (size,), dtype=np.float64)

    def observation(self, observation: Any) -> np.ndarray:
        base = self.env.unwrapped
        x, y = base.agent_pos
        head = [float(x), float(y), float(base.agent_dir), float(base.carrying is not None)]
        grid = np.asarray(base.grid.encode(), dtype=np.float64).ravel()
        return np.concatenate([np.array(head), grid])


WRAPPERS = {"minigrid-state": MiniGridState}


@dataclass(frozen=True)
class SparseTask:
    """One task of the suite: how to make it, how long to learn on it, why it is here."""

    name: str
    env_id: str
    budget: int  # env steps of learning
    why: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    wrapper: str | None = None  # a key of WRAPPERS
    requires: str | None = None  # the optional package the env comes from
    featurizer: str = "default"

    def make(self) -> gym.Env:
        """A fresh env of the task, wrapped as the suite plays it."""
        if self.requires is not None:
            # Importing the package registers its ids (a plain id, not Gymnasium's "module:id",
            # which geql's model files and specs refuse).
            importlib.import_module(self.requires)
        env = gym.make(self.env_id, **self.kwargs)
        return WRAPPERS[self.wrapper](env) if self.wrapper else env

    @property
    def available(self) -> bool:
        """Whether the package the task needs is installed."""
        return self.requires is None or importlib.util.find_spec(self.requires) is not None


TASKS: tuple[SparseTask, ...] = (
    SparseTask(
        "frozenlake-4x4-slippery", "FrozenLake-v1", 20_000,
        "Gymnasium's canonical sparse task: 1 at the goal, 0 elsewhere; one step in three "
        "slips sideways, so no policy is safe",
        {"map_name": "4x4", "is_slippery": True},
    ),
    SparseTask(
        "frozenlake-4x4", "FrozenLake-v1", 20_000,
        "deterministic: a greedy policy that loops between two squares never ends before the "
        "time limit, and an untrained one that always goes left never leaves the start",
        {"map_name": "4x4", "is_slippery": False},
    ),
    SparseTask(
        "frozenlake-8x8-slippery", "FrozenLake8x8-v1", 50_000,
        "the goal 14 steps away: random play reaches it in well under one episode in a hundred, "
        "so Q stays flat for hundreds of episodes",
        {"is_slippery": True},
    ),
    SparseTask(
        "frozenlake-8x8", "FrozenLake8x8-v1", 50_000,
        "deterministic and far: what an agent does while Q is flat decides everything",
        {"is_slippery": False},
    ),
    SparseTask(
        "minigrid-empty-5x5", "MiniGrid-Empty-5x5-v0", 20_000,
        "MiniGrid, the canonical sparse-reward suite: reward only at the goal (1 - 0.9 t / T); "
        "seven actions of which three move, so a flat Q's greedy action 0 turns on the spot",
        wrapper="minigrid-state", requires="minigrid",
    ),
    SparseTask(
        "minigrid-doorkey-5x5", "MiniGrid-DoorKey-5x5-v0", 50_000,
        "MiniGrid: pick up the key, open the door, reach the goal; the reward only at the goal",
        wrapper="minigrid-state", requires="minigrid",
    ),
)  # fmt: skip


def available_tasks() -> tuple[SparseTask, ...]:
    """The suite's tasks whose packages are installed."""
    return tuple(task for task in TASKS if task.available)


def task(name: str) -> SparseTask:
    """The suite's task called ``name`` (a KeyError naming the tasks otherwise)."""
    for candidate in TASKS:
        if candidate.name == name:
            return candidate
    raise KeyError(f"no sparse-suite task {name!r}; the tasks are {[t.name for t in TASKS]}")


def random_returns(env: gym.Env, episodes: int, seed: int) -> tuple[np.ndarray, int, int]:
    """The uniform random policy over ``episodes`` episodes of ``env``.

    Returns each episode's return, the steps played and how many of them paid a nonzero reward.
    """
    rng = np.random.default_rng(seed)
    n_actions = int(env.action_space.n)
    returns = np.empty(episodes)
    steps = paid = 0
    env.reset(seed=seed)
    for i in range(episodes):
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(int(rng.integers(n_actions)))
            total += float(reward)
            steps += 1
            paid += reward != 0
            done = terminated or truncated
        returns[i] = total
        env.reset()
    return returns, steps, int(paid)


def nonzero_fraction(env: gym.Env, episodes: int, seed: int) -> float:
    """The share of a uniform random policy's steps that pay a nonzero reward in ``env``."""
    _, steps, paid = random_returns(env, episodes, seed)
    return paid / steps
