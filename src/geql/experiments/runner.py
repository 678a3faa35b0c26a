"""Expand a spec into trial jobs, run what is not on disk yet, and store each trial as it ends.

Seeding: trial ``t`` of the spec's ``c``-th config uses
``numpy.random.SeedSequence(entropy=spec.seed, spawn_key=(c, t))``, so a trial's numbers depend on
neither the worker that ran it, nor the order, nor the chunking, nor the total trial count.

Work is sent to the backend in chunks of several trials, sized from measured trial times so that
a task takes about ``target_task_seconds``: many short trials then share one task's round trip
to a worker, while long ones go out one by one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

import geql.envs  # noqa: F401  (registers the geql/ ids)
from geql import __version__
from geql.api import choose
from geql.assembly import check_action_space
from geql.errors import ConfigError, EnvironmentMismatchError, GeqlError
from geql.experiments.backends import Backend, TaskCrashed
from geql.experiments.provenance import tally
from geql.experiments.shared import prepare_shared
from geql.experiments.specs import ExperimentSpec, check_env_registered
from geql.experiments.store import ResultStore
from geql.experiments.trials import TrialFn, TrialJob, TrialOutcome, run_chunk, run_trial
from geql.featurizers import default_featurizer
from geql.tensorboard_log import check_log_root

SEEDING = "numpy.random.SeedSequence(entropy=root_seed, spawn_key=(config_index, trial_index))"
MAX_CHUNK = 256


@dataclass(frozen=True)
class RunPlan:
    """A spec at one scale: how many trials of how many episodes, and where they go."""

    spec: ExperimentSpec
    scale: str
    trials: int
    episodes: int | None  # None: a budget of ``steps`` env steps per trial instead
    steps: int | None = None

    @property
    def spec_hash(self) -> str:
        return self.spec.spec_hash(self.episodes, self.steps)

    @property
    def budget(self) -> str:
        """``"300 episodes"`` or ``"5,000,000 env steps"`` per trial."""
        if self.steps is not None:
            return f"{self.steps:,} env steps"
        return f"{self.episodes:,} episodes"

    @property
    def folder_name(self) -> str:
        """``<spec>`` at paper scale, ``<spec>-<scale>`` otherwise, so scales never collide."""
        return self.spec.name if self.scale == "paper" else f"{self.spec.name}-{self.scale}"

    def jobs(self) -> list[TrialJob]:
        """All trial jobs, interleaved across configs so that chunks mix cheap and dear ones."""
        # Registered: the spec was validated.
        env_specs = {env_id: gym.spec(env_id) for env_id in self.spec.env_ids()}
        return [
            TrialJob(
                config=config.name,
                config_index=index,
                trial=trial,
                root_seed=self.spec.seed,
                env_id=self.spec.env_for(config),
                env_kwargs=dict(self.spec.env_kwargs),
                featurizer=self.spec.featurizer_for(config),
                approximator=config.approximator,
                exploration=config.exploration,
                agent_kwargs=self.spec.agent_options(config),
                episodes=self.episodes,
                step_info=self.spec.step_info,
                greedy_episodes=self.spec.greedy_episodes,
                model_size=self.spec.compute,
                env_spec=env_specs[self.spec.env_for(config)],
                steps=self.steps,
            )
            for trial in range(self.trials)
            for index, config in enumerate(self.spec.configs)
        ]

    def manifest(self) -> dict[str, Any]:
        """What ``manifest.json`` records about this run."""
        now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        return {
            "spec_name": self.spec.name,
            "spec": self.spec.to_dict(),
            "spec_hash": self.spec_hash,
            "results_identity": self.spec.results_identity(self.episodes, self.steps),
            "geql_version": __version__,
            "scale": self.scale,
            "trials": self.trials,
            "episodes": self.episodes,
            **({"steps": self.steps} if self.steps is not None else {}),
            "root_seed": self.spec.seed,
            "seeding": SEEDING,
            "configs": [
                {
                    "name": config.name,
                    "config_index": index,
                    "spawn_keys": [[index, trial] for trial in range(self.trials)],
                }
                for index, config in enumerate(self.spec.configs)
            ],
            "created": now,
            "updated": now,
        }


def make_plan(
    spec: ExperimentSpec,
    scale: str = "paper",
    trials: int | None = None,
    episodes: int | None = None,
    steps: int | None = None,
) -> RunPlan:
    """The plan for ``spec`` at ``scale``, with optional trial and budget overrides.

    ``episodes`` or ``steps`` replaces the scale's budget, whichever kind the scale has.
    """
    check_env_registered(spec)
    base = spec.scale(scale)
    trials = base.trials if trials is None else trials
    if episodes is not None and steps is not None:
        raise ConfigError("give --episodes or --steps, not both")
    if episodes is None and steps is None:
        episodes, steps = base.episodes, base.steps
    budget, what = (episodes, "--episodes") if steps is None else (steps, "--steps")
    if trials < 1 or budget is None or budget < 1:
        raise ConfigError(f"--trials and {what} must be >= 1, got {trials} and {budget}")
    limit = MAX_EPISODES if steps is None else MAX_STEPS
    if trials > MAX_TRIALS or budget > limit:
        raise ConfigError(
            f"--trials must be at most {MAX_TRIALS:,} and {what} at most {limit:,} "
            f"per trial, got {trials:,} and {budget:,}"
        )
    return RunPlan(spec, scale, trials, episodes, steps)


# Far beyond any figure (the paper's largest is 5000 trials), small enough that the job list
# and the store's bookkeeping fit in memory: a typo such as --trials 10000000000 fails at once.
MAX_TRIALS = 1_000_000
MAX_EPISODES = 100_000_000
MAX_STEPS = 10_000_000_000


def check_runnable(spec: ExperimentSpec) -> None:
    """What a spec's trials will need, checked once before any trial runs.

    The env is made with the spec's options (an unknown id or a bad option fails here, not in
    every trial), its action space must be ``Discrete``, and configs that need discrete states
    need an observation space a tabular featurizer can number. Agent options were checked when
    the spec was loaded.
    """
    for env_id in spec.env_ids():
        _check_env_runnable(spec, env_id)


def _check_env_runnable(spec: ExperimentSpec, env_id: str) -> None:
    """:func:`check_runnable` for the configs that play ``env_id``."""
    where = f"spec {spec.name!r}"
    try:
        env = gym.make(env_id, **spec.env_kwargs)
    except GeqlError as error:
        raise ConfigError(f"{where}: env_kwargs {spec.env_kwargs}: {error}") from error
    except (gym.error.Error, TypeError, ValueError, ImportError) as error:
        raise ConfigError(f"{where}: cannot make env {env_id!r}: {error}") from error
    try:
        check_action_space(env)
        if spec.featurizer == "visual" and not (
            isinstance(env.observation_space, gym.spaces.Dict)
            and "rgb" in env.observation_space.spaces
        ):
            raise ConfigError(
                f"{where}: the visual featurizer needs frames ('rgb' in a Dict observation), "
                f"but {env_id} observes {env.observation_space}"
            )
        for config in (c for c in spec.configs if spec.env_for(c) == env_id):
            choice = choose(config.approximator, config.exploration, spec.featurizer_for(config))
            try:
                choice.agent.check_requirements()
            except ConfigError as error:
                raise ConfigError(f"{where}, config {config.name!r}: {error}") from error
            if choice.discrete_states:
                try:
                    default_featurizer(env.observation_space, tabular=True)
                except EnvironmentMismatchError as error:
                    raise ConfigError(f"{where}, config {config.name!r}: {error}") from error
    finally:
        env.close()


@dataclass
class RunSummary:
    """What a run did; ``failed`` lists trials that failed after every retry."""

    run_dir: Path
    total: int
    skipped: int
    completed: int
    corrupt: int
    failed: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    backup: Path | None = None
    tasks: int = 0
    # What happened to manifest.json under the run ("deleted", "changed"), each time it was
    # found so and written back from the run's own record.
    manifest_restored: list[str] = field(default_factory=list)
    # The software environments (provenance.describe; None: not recorded) of the run's trials,
    # those found done and those computed now, with their counts: more than one after a
    # resume under another install, or on a cluster of unlike machines.
    environments: dict[str | None, int] = field(default_factory=dict)

    def note_environment(self, environment: Any) -> None:
        """Count one trial under ``environment`` (a trial's recorded dict, or None)."""
        tally(self.environments, environment)


class _ChunkSizer:
    """Chunk sizes that aim at ``target`` seconds per task, from the trial times seen so far."""

    def __init__(self, target: float, capacity: int) -> None:
        self.target = target
        self.capacity = capacity
        self.trials = 0
        self.seconds = 0.0

    def observe(self, seconds: float) -> None:
        self.trials += 1
        self.seconds += seconds

    def size(self, remaining: int) -> int:
        if self.trials == 0:
            return 1
        per_trial = max(self.seconds / self.trials, 1e-6)
        wanted = max(1, min(MAX_CHUNK, round(self.target / per_trial)))
        # Near the end, smaller chunks keep every worker busy until the last trial.
        return max(1, min(wanted, math.ceil(remaining / self.capacity)))


def run_experiment(
    plan: RunPlan,
    run_dir: str | Path,
    backend: Backend,
    *,
    retries: int = 2,
    progress: bool | None = None,
    force: bool = False,
    trial_fn: TrialFn = run_trial,
    target_task_seconds: float = 2.0,
    tensorboard: str | Path | None = None,
) -> RunSummary:
    """Run every trial of ``plan`` that ``run_dir`` does not hold yet; see the module docstring.

    Finished trials are skipped, corrupt files are moved aside and recomputed, failed trials are
    retried up to ``retries`` times and then listed in the summary and ``failures.json``. With
    ``tensorboard``, every trial run logs its episodes under ``tensorboard/<run folder>``.
    ``progress``: a progress bar over the trials; ``None`` (the default) shows it on a terminal
    only (tqdm's ``disable=None``), so a log file or a pipe gets none.
    """
    if retries < 0:
        raise ConfigError(f"--retries must be >= 0, got {retries}")
    start = time.perf_counter()
    check_runnable(plan.spec)
    board_root = None
    if tensorboard is not None:
        board_root = str(check_log_root(tensorboard).resolve() / Path(run_dir).name)
    store = ResultStore(run_dir)
    with store.lock():
        backup = store.prepare(plan.manifest(), force=force)
        store.remove_temp_files()
        shared = prepare_shared(plan.spec, store)
        jobs = [
            dataclasses.replace(job.with_shared(Path(run_dir), shared), tensorboard_dir=board_root)
            for job in plan.jobs()
        ]
        pending: deque[TrialJob] = deque()
        corrupt = 0
        found: list[Any] = []
        for job in jobs:
            status, identity = store.check_trial_record(
                job.config, job.trial, plan.episodes, plan.spec_hash, plan.steps
            )
            corrupt += status == "corrupt"
            if status != "ok":
                pending.append(job)
            else:
                found.append((identity or {}).get("environment"))
        summary = RunSummary(
            Path(run_dir), len(jobs), len(jobs) - len(pending), 0, corrupt, backup=backup
        )
        for environment in found:
            summary.note_environment(environment)
        meta: dict[str, Any] = {"spec_hash": plan.spec_hash, "spec_name": plan.spec.name}
        if plan.steps is not None:
            meta["steps"] = plan.steps  # the budget, so a trial file names it
        try:
            _execute(
                store,
                pending,
                backend,
                summary,
                meta,
                retries,
                progress,
                trial_fn,
                target_task_seconds,
                f"{plan.spec.name} ({plan.scale})",
            )
        finally:
            # Also when interrupted: the finished trials are only worth keeping with a manifest.
            _restore_manifest(store, summary)
    summary.seconds = time.perf_counter() - start
    return summary


def _restore_manifest(store: ResultStore, summary: RunSummary) -> None:
    what = store.restore_manifest()
    if what is not None:
        summary.manifest_restored.append(what)


def _store_outcome(
    store: ResultStore,
    job: TrialJob,
    outcome: TrialOutcome,
    meta: dict[str, Any],
    summary: RunSummary,
) -> None:
    """Write a finished trial with its identity, and count it."""
    environment = {"environment": outcome.environment} if outcome.environment else {}
    identity = {**meta, "spawn_key": list(job.spawn_key), **environment}
    store.write_trial(job.config, job.trial, outcome.columns, identity)
    summary.completed += 1
    summary.note_environment(outcome.environment)
    _restore_manifest(store, summary)


def _execute(
    store: ResultStore,
    pending: deque[TrialJob],
    backend: Backend,
    summary: RunSummary,
    meta: dict[str, Any],
    retries: int,
    progress: bool | None,
    trial_fn: TrialFn,
    target: float,
    label: str,
) -> None:
    solo: deque[TrialJob] = deque()  # retried trials go alone, so a crash names its culprit
    attempts: dict[tuple[str, int], int] = {}
    running: dict[int, list[TrialJob]] = {}
    sizer = _ChunkSizer(target, backend.capacity)
    bar = tqdm(
        total=len(pending),
        desc=label,
        unit="trial",
        disable=None if progress is None else not progress,
        dynamic_ncols=True,
        smoothing=0.05,
    )
    next_key = 0

    def fail(job: TrialJob, error: str) -> None:
        key = (job.config, job.trial)
        attempts[key] = attempts.get(key, 0) + 1
        if attempts[key] <= retries:
            solo.append(job)
            return
        summary.failed.append(
            {"config": job.config, "trial": job.trial, "attempts": attempts[key], "error": error}
        )
        bar.update(1)

    try:
        while pending or solo or running:
            while (pending or solo) and len(running) < backend.capacity:
                if solo:
                    chunk = [solo.popleft()]
                else:
                    size = sizer.size(len(pending))
                    chunk = [pending.popleft() for _ in range(min(size, len(pending)))]
                backend.submit(next_key, run_chunk, trial_fn, chunk)
                running[next_key] = chunk
                next_key += 1
                summary.tasks += 1
            bar.set_postfix(
                running=sum(map(len, running.values())), failed=len(summary.failed), refresh=False
            )
            for key, result in backend.wait_some():
                chunk = running.pop(key)
                if isinstance(result, TaskCrashed):
                    for job in chunk:
                        fail(job, str(result))
                    continue
                for job, outcome in zip(chunk, result, strict=True):
                    sizer.observe(outcome.seconds)
                    if outcome.error is not None:
                        fail(job, outcome.error)
                        continue
                    _store_outcome(store, job, outcome, meta, summary)
                    bar.update(1)
    finally:
        bar.set_postfix(running=0, failed=len(summary.failed))
        bar.close()
        store.write_failures(summary.failed)
