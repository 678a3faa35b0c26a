"""The worker side of a run: one trial job, and a chunk of them run in one task.

This module is what worker processes import (the fork server preloads it), so it imports geql's
learning side and nothing of the results side: in particular never PyArrow (the store), whose
allocator starts a background thread that a fork would copy mid-flight.
"""

from __future__ import annotations

import dataclasses
import functools
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from geql.api import make_agent
from geql.evaluation import evaluate_greedy
from geql.experiments.layout import (
    CORE_COLUMNS,
    FIT_OPTIONS,
    GREEDY_COLUMN,
    MODEL_BYTES_COLUMN,
    VISUAL_SYSTEM,
    shared_path,
)
from geql.experiments.provenance import software_environment
from geql.tensorboard_log import TensorBoardLog, fresh_folder
from geql.visual_system import VisualSystem


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs to run one trial, and nothing it would have to look up."""

    config: str
    config_index: int
    trial: int
    root_seed: int
    env_id: str
    env_kwargs: dict[str, Any]
    featurizer: str | None
    approximator: str
    exploration: str | None
    agent_kwargs: dict[str, Any]
    episodes: int | None  # None: a budget of ``steps`` env steps
    step_info: tuple[str, ...] | None = None  # None: what the env declares
    visual_system: str | None = None  # the run's shared visual system (path), if any
    visual_system_sha256: str | None = None
    greedy_episodes: int | None = None  # evaluate the greedy policy this often after learning
    tensorboard_dir: str | None = None  # log the episodes to TensorBoard under this folder
    model_size: bool = False  # record the saved model's size (bytes) after the run
    # The run's gymnasium.EnvSpec for env_id: a worker makes the env the run's process
    # registered (in code) without registering it again, and a spec never names a module.
    env_spec: Any = None
    # A budget of env steps (``learn(total_timesteps=...)``) instead of ``episodes`` (None).
    steps: int | None = None

    def make_env(self) -> Any:
        """A fresh env for this trial (a ``gymnasium.Env``)."""
        return gym.make(self.env_spec or self.env_id, **self.env_kwargs)

    def with_shared(self, run_dir: Path, shared: dict[str, str]) -> TrialJob:
        """The job, told where the run's shared artefacts are (see geql.experiments.shared)."""
        if VISUAL_SYSTEM not in shared:
            return self
        path = str(shared_path(run_dir, VISUAL_SYSTEM).resolve())
        return dataclasses.replace(
            self, visual_system=path, visual_system_sha256=shared[VISUAL_SYSTEM]
        )

    @property
    def spawn_key(self) -> tuple[int, int]:
        return (self.config_index, self.trial)

    def seed_sequence(self) -> np.random.SeedSequence:
        """The trial's own seed, spawned from the spec's root seed by (config, trial)."""
        return np.random.SeedSequence(entropy=self.root_seed, spawn_key=self.spawn_key)


@dataclass
class TrialOutcome:
    """A finished trial: its columns, or the error that stopped it."""

    config: str
    trial: int
    columns: dict[str, np.ndarray] | None
    error: str | None
    seconds: float
    # The worker's software and processor (geql.experiments.provenance), stored with the trial.
    environment: dict[str, str] | None = None


TrialFn = Callable[[TrialJob], dict[str, np.ndarray]]


def run_trial(job: TrialJob) -> dict[str, np.ndarray]:
    """Train one agent for ``job.episodes`` episodes (or ``job.steps`` env steps); its columns.

    On a step budget the trial holds however many episodes the steps took (geql's agents end
    on the episode that reaches the budget; SB3's leave out an episode the budget cut short).
    """
    env = job.make_env()
    try:
        kwargs = dict(job.agent_kwargs)
        if job.visual_system is not None:
            system = _load_visual_system(job.visual_system, job.visual_system_sha256)
            kwargs["visual_system"] = system
            for key in FIT_OPTIONS:  # they shaped the shared system already
                if key != "n_clusters":
                    kwargs.pop(key, None)
        elif job.featurizer:
            kwargs["featurizer"] = job.featurizer
        agent = make_agent(
            env, job.approximator, job.exploration, seed=job.seed_sequence(), **kwargs
        )
        if job.step_info is not None:
            agent.record_step_info(job.step_info)
        board = None
        if job.tensorboard_dir is not None:
            # A trial recomputed after an interrupted attempt gets a folder of its own.
            folder = Path(job.tensorboard_dir) / job.config
            board = TensorBoardLog(fresh_folder(folder, f"trial-{job.trial}", first=None))
        try:
            budget = (
                {"episodes": job.episodes} if job.steps is None else {"total_timesteps": job.steps}
            )
            agent.learn(progress_bar=False, tensorboard_log=board, **budget)
        finally:
            if board is not None:
                board.close()
        # learn returns the returns; the agent's history_ holds every per-episode column.
        columns = agent.history_.to_dict()
        rows = len(columns["return"])
        if rows == 0:  # an SB3 agent whose budget cut its first episode short
            raise ValueError(
                f"{job.config}: its budget of {job.steps:,} env steps ended before its first "
                "episode did, which leaves no return to record; give more --steps"
            )
        if job.greedy_episodes:
            columns[GREEDY_COLUMN] = _greedy_column(agent, job, rows)
        if job.model_size:
            columns[MODEL_BYTES_COLUMN] = _model_bytes_column(agent, rows)
        return columns
    finally:
        env.close()


def _model_bytes_column(agent: Any, rows: int) -> np.ndarray:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.npz"
        agent.save(path)
        size = path.stat().st_size
    column = np.full(rows, np.nan)
    column[-1] = float(size)
    return column


def _greedy_column(agent: Any, job: TrialJob, rows: int) -> np.ndarray:
    """The column holding the greedy evaluation (fresh env, its own seed from the trial's)."""
    env = job.make_env()
    try:
        stream = np.random.SeedSequence(job.root_seed, spawn_key=(*job.spawn_key, 1 << 16))
        seed = int(stream.generate_state(1)[0])
        returns = evaluate_greedy(agent, env, job.greedy_episodes, seed)
    finally:
        env.close()
    column = np.full(rows, np.nan)
    column[-1] = float(returns.mean())
    return column


@functools.lru_cache(maxsize=4)
def _load_visual_system(path: str, sha256: str | None) -> VisualSystem:
    """The run's shared visual system, read once per worker process and checked by hash."""
    return VisualSystem.load(path, sha256)


def run_chunk(trial_fn: TrialFn, jobs: list[TrialJob]) -> list[TrialOutcome]:
    """Run several trials in one task; a failing trial is reported, the others still run."""
    outcomes = []
    for job in jobs:
        start = time.perf_counter()
        try:
            columns = trial_fn(job)
            _check_columns(columns, job.episodes)
            error = None
        except Exception:  # noqa: BLE001 - a trial's failure is data for the retry logic
            columns, error = None, traceback.format_exc(limit=8)
        outcomes.append(
            TrialOutcome(
                job.config,
                job.trial,
                columns,
                error,
                time.perf_counter() - start,
                software_environment(),
            )
        )
    return outcomes


def _check_columns(columns: dict[str, np.ndarray], episodes: int | None) -> None:
    """Core columns present, every column one row per episode (``None``: any number >= 1)."""
    for name, dtype in CORE_COLUMNS.items():
        if name not in columns:
            raise ValueError(f"the agent's history has no {name!r} column")
        columns[name] = np.asarray(columns[name], dtype=dtype)
    expected = len(columns["return"]) if episodes is None else episodes
    if expected < 1:
        raise ValueError("the trial finished no episode within its budget of env steps")
    for name, values in columns.items():
        if len(values) != expected:
            raise ValueError(f"column {name!r} has {len(values)} rows, expected {expected}")
