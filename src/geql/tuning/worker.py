"""The worker side of ``geql tune``: train one agent on one seed and measure it.

What a backend's worker runs, so it imports geql's learning side only: never Optuna (the driver
talks to the study) nor PyArrow (see :mod:`geql.experiments.trials`).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from geql.api import make_agent
from geql.evaluation import evaluate_greedy

METRICS = ("greedy", "last-k", "auc")
# The greedy evaluation's env seed is the agent's seed plus this: tuning seeds (1000 up) and
# held-out seeds (0 up) stay disjoint after the shift too.
GREEDY_SEED_OFFSET = 10_000


@dataclass(frozen=True)
class SeedTask:
    """One agent trained on one seed: everything a worker needs, nothing it looks up."""

    env_id: str
    approximator: str
    exploration: str | None
    preset: str
    params: dict[str, Any]
    seed: int
    budget: int  # env steps (agent.learn(total_timesteps=...))
    metric: str
    eval_episodes: int
    last_k: int
    env_spec: Any = None  # the driver's gymnasium.EnvSpec, for envs registered in its code

    def make_env(self) -> gym.Env:
        """A fresh env for this task."""
        return gym.make(self.env_spec or self.env_id)


SeedFn = Callable[[SeedTask], float]


def train_and_measure(task: SeedTask) -> float:
    """Train ``task``'s agent for its budget and return its metric.

    ``greedy``: the mean return of the greedy policy over ``eval_episodes`` fresh episodes after
    training; ``last-k``: the mean of the last ``last_k`` training episodes' returns; ``auc``:
    the mean training return over the whole run (the area under the learning curve per episode).
    """
    env = task.make_env()
    try:
        agent = make_agent(
            env,
            task.approximator,
            task.exploration,
            seed=task.seed,
            preset=task.preset,
            **task.params,
        )
        returns = np.asarray(agent.learn(total_timesteps=task.budget), dtype=np.float64)
        if task.metric == "last-k":
            return float(returns[-task.last_k :].mean())
        if task.metric == "auc":
            return float(returns.mean())
        eval_env = task.make_env()
        try:
            seed = task.seed + GREEDY_SEED_OFFSET
            return float(evaluate_greedy(agent, eval_env, task.eval_episodes, seed).mean())
        finally:
            eval_env.close()
    finally:
        env.close()


def run_seed(fn: SeedFn, task: SeedTask) -> dict[str, Any]:
    """``fn(task)`` as a result record; an exception is returned, not raised.

    A failing trial is data for the driver's retry logic; only a dead worker comes back as the
    backend's ``TaskCrashed``. ``seconds`` is the task's wall time, ``cpu_seconds`` the worker
    process's CPU time over it (every thread: torch's, Numba's): on a shared machine the wall
    time depends on the neighbours, the CPU time much less.
    """
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        value, error = float(fn(task)), None
        if not np.isfinite(value):
            value, error = None, f"the metric is not finite ({value})"
    except Exception:  # noqa: BLE001 - the driver records it and retries
        value, error = None, traceback.format_exc(limit=8)
    return {
        "seed": task.seed,
        "value": value,
        "error": error,
        "seconds": time.perf_counter() - start,
        "cpu_seconds": time.process_time() - cpu_start,
    }
