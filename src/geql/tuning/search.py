"""The search loop: Optuna's ask-and-tell in the driver, one task per (trial, seed) on a backend.

A trial is ``k`` seeds run one after another: after each, the running mean goes to the study as
the intermediate value at step ``seeds done``, and the median pruner may stop the trial there.
Every trial uses the same tuning seeds (common random numbers), so the pruner compares trials
on the same draws. Up to the backend's capacity trials run at once; the TPE sampler's
``constant_liar`` keeps parallel asks from landing on the same point.

Optuna is imported inside the functions: it is the ``tune`` extra, never needed by the core.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from geql.assembly import choose, resolve_parameters
from geql.errors import ConfigError, GeqlError
from geql.experiments.backends import Backend, TaskCrashed
from geql.tuning.folder import params_key, read_result, write_result
from geql.tuning.space import SearchSpace
from geql.tuning.worker import SeedFn, SeedTask, run_seed

MAX_ATTEMPTS = 3  # a (trial, seed) whose task fails is run at most this many times
FOLDER_ATTR = "geql_folder"  # the user attribute naming the run folder that asked a trial
INTERRUPTED_ATTR = "geql_interrupted"


def import_optuna() -> Any:
    """Optuna, or a one-line ConfigError saying how to install it."""
    try:
        import optuna
    except ImportError:
        raise ConfigError("geql tune needs Optuna: pip install 'geql[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # multivariate TPE and constant_liar are marked experimental; geql chose them knowingly.
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def distributions(space: SearchSpace) -> dict[str, Any]:
    """Optuna's distribution for every searched dimension."""
    optuna = import_optuna()
    found: dict[str, Any] = {}
    for d in space.searched():
        if d.choices is not None:
            found[d.name] = optuna.distributions.CategoricalDistribution(d.choices)
        elif d.kind == "int":
            found[d.name] = optuna.distributions.IntDistribution(int(d.low), int(d.high), log=d.log)
        else:
            found[d.name] = optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
    return found


@dataclass
class TaskPlan:
    """What every task of a run shares: the env, the components, budget and metric."""

    env_id: str
    env_spec: Any
    space: SearchSpace
    budget: int
    metric: str
    eval_episodes: int
    last_k: int
    seed_fn: SeedFn
    out: Path

    def task(self, overrides: dict[str, Any], seed: int) -> SeedTask:
        """The task training ``overrides`` on ``seed``."""
        return SeedTask(
            self.env_id,
            self.space.approximator,
            self.space.exploration,
            self.space.preset,
            overrides,
            seed,
            self.budget,
            self.metric,
            self.eval_episodes,
            self.last_k,
            self.env_spec,
        )


@dataclass
class _Job:
    """A set of parameters being run over its seeds (a trial, or one side of the evaluation)."""

    name: Any
    overrides: dict[str, Any]
    seeds: list[int]
    values: list[float] = field(default_factory=list)
    attempts: int = 0
    trial: Any = None

    @property
    def key(self) -> str:
        return params_key(self.overrides)

    @property
    def next_seed(self) -> int:
        return self.seeds[len(self.values)]


class Runner:
    """Runs jobs' seeds on a backend, reusing finished seeds from the run folder."""

    def __init__(self, plan: TaskPlan, backend: Backend) -> None:
        self.plan = plan
        self.backend = backend
        self.computed = 0  # tasks run by this process (not read back from the folder)

    def submit_or_reuse(self, job: _Job) -> bool:
        """Submit the job's next seed; ``False`` if it was already in the folder (no task)."""
        cached = read_result(self.plan.out, job.key, job.next_seed)
        if cached is not None:
            job.values.append(float(cached["value"]))
            return False
        task = self.plan.task(job.overrides, job.next_seed)
        self.backend.submit(job.name, run_seed, self.plan.seed_fn, task)
        return True

    def outcome(self, job: _Job, result: Any) -> str | None:
        """Record one finished task: ``None`` if it succeeded, else its error once retries end."""
        self.computed += 1
        error = str(result) if isinstance(result, TaskCrashed) else result["error"]
        if error is None:
            write_result(self.plan.out, job.key, result | {"params": job.overrides})
            job.values.append(float(result["value"]))
            job.attempts = 0
            return None
        job.attempts += 1
        if job.attempts < MAX_ATTEMPTS:
            task = self.plan.task(job.overrides, job.next_seed)
            self.backend.submit(job.name, run_seed, self.plan.seed_fn, task)
            return None
        return error.strip().splitlines()[-1] if error.strip() else "failed"


def recover_interrupted(study: Any, folder_id: str) -> list[int]:
    """Mark this folder's trials left RUNNING by a killed driver failed; re-enqueue their params.

    Only trials this folder asked are touched (another driver may share a storage URL); the
    folder's lock says no driver of this folder is alive. Their finished seeds are in the
    folder, so the re-enqueued trial computes only what is missing.
    """
    optuna = import_optuna()
    recovered = []
    for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        if trial.user_attrs.get(FOLDER_ATTR) != folder_id:
            continue
        handle = optuna.trial.Trial(study, trial._trial_id)
        handle.set_user_attr(INTERRUPTED_ATTR, True)
        study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
        study.enqueue_trial(trial.params, user_attrs={"geql_resumes": trial.number})
        recovered.append(trial.number)
    return recovered


def finished_count(study: Any) -> int:
    """Trials that count towards ``--trials``: complete, pruned, or failed for good."""
    optuna = import_optuna()
    states = optuna.trial.TrialState
    return sum(
        1
        for t in study.get_trials(deepcopy=False)
        if t.state in (states.COMPLETE, states.PRUNED)
        or (t.state == states.FAIL and not t.user_attrs.get(INTERRUPTED_ATTR))
    )


def run_search(
    study: Any,
    runner: Runner,
    seeds: list[int],
    remaining: int,
    folder_id: str,
    on_trial_done: Callable[[], None] = lambda: None,
) -> None:
    """Ask, run and tell ``remaining`` trials."""
    optuna = import_optuna()
    states = optuna.trial.TrialState
    space = runner.plan.space
    dists = distributions(space)
    choice = choose(space.approximator, space.exploration)
    running: dict[int, _Job] = {}
    asked = done = 0

    def finish(job: _Job, state: Any, error: str | None = None) -> None:
        nonlocal done
        job.trial.set_user_attr("values", job.values)
        if error is not None:
            job.trial.set_user_attr("error", error)
        value = float(np.mean(job.values)) if state == states.COMPLETE else None
        study.tell(job.trial, value, state=state)
        running.pop(job.name, None)
        done += 1
        on_trial_done()

    def advance(job: _Job) -> None:
        """Submit the job's next seed, or prune or complete it when the seeds say so."""
        while True:
            if len(job.values) == len(seeds):
                finish(job, states.COMPLETE)
                return
            before = len(job.values)
            if runner.submit_or_reuse(job):
                return
            if _pruned(job, before):
                finish(job, states.PRUNED)
                return

    def start(trial: Any) -> None:
        nonlocal done
        trial.set_user_attr(FOLDER_ATTR, folder_id)
        overrides = space.overrides(trial.params)
        job = _Job(trial.number, overrides, seeds, trial=trial)
        try:  # a sample whose values clash (a floor above its start, ...) is no agent
            resolve_parameters(choice, space.preset, overrides, where="trial")
        except ConfigError as error:
            running[job.name] = job
            finish(job, states.FAIL, str(error))
            return
        running[job.name] = job
        advance(job)

    while done < remaining:
        while len(running) < runner.backend.capacity and asked < remaining:
            asked += 1
            start(study.ask(dists))
        if not running:
            continue
        for name, result in runner.backend.wait_some():
            job = running[name]
            before = len(job.values)
            error = runner.outcome(job, result)
            if error is not None:
                finish(job, states.FAIL, error)
            elif len(job.values) > before:
                if len(job.values) < len(seeds) and _pruned(job, before):
                    finish(job, states.PRUNED)
                else:
                    advance(job)


def _pruned(job: _Job, before: int) -> bool:
    """Report the running mean after a new seed; whether the pruner stops the trial."""
    if len(job.values) == before:
        return False
    step = len(job.values)
    job.trial.report(float(np.mean(job.values)), step)
    return step < len(job.seeds) and job.trial.should_prune()


def evaluate(
    runner: Runner, candidates: dict[str, dict[str, Any]], seeds: list[int]
) -> dict[str, list[float]]:
    """Each candidate's metric on every held-out seed, all seeds at once: ``{name: values}``."""
    jobs = {
        (name, seed): _Job((name, seed), overrides, [seed])
        for name, overrides in candidates.items()
        for seed in seeds
    }
    waiting = {key for key, job in jobs.items() if runner.submit_or_reuse(job)}
    while waiting:
        for key, result in runner.backend.wait_some():
            job = jobs[key]
            error = runner.outcome(job, result)
            if error is not None:
                raise GeqlError(
                    f"the held-out evaluation of the {key[0]} parameters failed on seed "
                    f"{key[1]}: {error}"
                )
            if job.values:
                waiting.discard(key)
    return {name: [jobs[(name, seed)].values[0] for seed in seeds] for name in candidates}
