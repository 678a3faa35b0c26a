"""``geql.tune``: search the components' hyperparameters, then test the best on held-out seeds.

Everything is checked before any trial runs (the env, the components, the space, the seeds, a
rerun's settings). The study lives in an Optuna storage (by default a journal file in the run
folder); rerunning the same call on the same folder resumes it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from geql.api import make_agent, make_env
from geql.config import is_count
from geql.errors import ConfigError
from geql.experiments.backends import make_backend
from geql.experiments.stats import welch_test
from geql.presets import DEFAULT_PRESET
from geql.tuning import report
from geql.tuning.folder import JOURNAL_FILE, check_settings, locked, recorded_folder
from geql.tuning.search import (
    Runner,
    TaskPlan,
    evaluate,
    finished_count,
    import_optuna,
    recover_interrupted,
    run_search,
)
from geql.tuning.space import SearchSpace, build_space, read_space_file
from geql.tuning.worker import METRICS, SeedFn, train_and_measure

TUNING_SEED_BASE = 1000  # tuning seeds 1000, 1001, ...; held-out seeds 0 .. n - 1 (the docs')
MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` found and where it wrote it.

    ``best_params`` are ``make_agent``'s keyword arguments over the preset (``best_toml`` holds
    them with the components); ``evaluation`` the held-out comparison (``None`` if no trial
    completed): ``seeds``, ``tuned`` and ``defaults`` (``mean``, ``stderr``, ``values``),
    ``welch``, and ``tuned_is_preset`` (then the two sides are one training, ``welch`` is
    ``None``).
    """

    best_params: dict[str, Any] | None
    best_value: float | None
    best_trial: int | None
    evaluation: dict[str, Any] | None
    out: Path
    best_toml: Path | None
    report: Path
    summary: Path
    tasks_computed: int


def tune(
    env_id: str,
    approximator: str = "booster",
    exploration: str | None = "uniform",
    *,
    trials: int = 20,
    budget: int = 30_000,
    seeds: int = 3,
    metric: str = "greedy",
    preset: str = DEFAULT_PRESET,
    space: str | os.PathLike[str] | dict[str, Any] | None = None,
    eval_seeds: int | Sequence[int] = 10,
    tune_seeds: Sequence[int] | None = None,
    eval_episodes: int = 10,
    last_k: int = 10,
    workers: int | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    out: str | os.PathLike[str] | None = None,
    storage: str | None = None,
    study_name: str | None = None,
    sampler_seed: int = 0,
    pruner_startup: int = 5,
    progress: bool | None = None,
    seed_fn: SeedFn = train_and_measure,
) -> TuneResult:
    """Tune ``approximator`` (with ``exploration``) on ``env_id``; see docs/guide/tuning.md.

    Parameters
    ----------
    env_id
        A Gymnasium id (geql's are registered).
    approximator, exploration
        The components, as :func:`geql.make_agent` takes them (``sb3-dqn``, ``sb3-ppo`` too).
    trials
        Trials in the study (a rerun with more continues it).
    budget
        Env steps each seed trains for (``agent.learn(total_timesteps=budget)``).
    seeds
        Seeds per trial (tuning seeds ``1000 ..``), or give ``tune_seeds``.
    metric
        ``"greedy"`` (greedy return after training, over ``eval_episodes``), ``"last-k"``
        (mean of the last ``last_k`` training episodes) or ``"auc"`` (mean training return).
    preset
        The base values: fixed parameters keep them, the defaults are evaluated with them.
    space
        A space file (TOML) or its content, narrowing or fixing the declared space.
    eval_seeds
        Held-out seeds: a count ``n`` (seeds ``0 .. n - 1``) or a list; never a tuning seed.
    workers, backend, ray_address
        Where tasks run (as ``geql run``).
    out
        The run folder (default ``results/tune/<study name>``).
    storage, study_name
        An Optuna storage URL (default: a journal file in ``out``) and the study's name.
    sampler_seed, pruner_startup
        The TPE sampler's seed; trials the median pruner waits for before it prunes.
    progress
        A progress bar over trials (``None``: when the output is a terminal).
    seed_fn
        What a task computes from a :class:`~geql.tuning.worker.SeedTask` (tests replace it).
    """
    began = time.perf_counter()
    optuna = import_optuna()
    checked = plan_study(
        env_id, approximator, exploration, trials=trials, budget=budget, seeds=seeds,
        metric=metric, preset=preset, space=space, eval_seeds=eval_seeds, tune_seeds=tune_seeds,
        eval_episodes=eval_episodes, last_k=last_k, out=out, study_name=study_name,
    )  # fmt: skip
    search_space, out, settings = checked.space, checked.out, checked.settings
    folder_id = check_settings(out, settings)
    with locked(out):
        study = _open_study(optuna, out, storage, checked.study_name, sampler_seed, pruner_startup)
        recover_interrupted(study, folder_id)
        if not study.get_trials(deepcopy=False):
            base = search_space.base_sample()
            if base is not None:  # the defaults as the first trial: the best is never worse
                study.enqueue_trial(base, user_attrs={"geql_base": True})
        plan = TaskPlan(
            env_id, checked.env_spec, search_space, budget, metric, eval_episodes, last_k,
            seed_fn, out,
        )  # fmt: skip
        runner_backend = make_backend(backend, workers, ray_address)
        try:
            runner = Runner(plan, runner_backend)
            done = finished_count(study)
            remaining = max(0, trials - done)
            bar = _progress(trials, done, progress)
            try:
                run_search(
                    study, runner, checked.tune_seeds, remaining, folder_id, lambda: bar.update(1)
                )
            finally:
                bar.close()
            evaluation, best = _evaluate_best(
                optuna, study, runner, search_space, checked.eval_seeds
            )
        finally:
            runner_backend.close()
        summary = report.summarize(study, search_space, settings, evaluation, best, optuna, out)
        summary["invocation_seconds"] = time.perf_counter() - began
        paths = report.write_outputs(out, summary, search_space)
    return TuneResult(
        best_params=best["params"] if best else None,
        best_value=best["value"] if best else None,
        best_trial=best["number"] if best else None,
        evaluation=evaluation,
        out=out,
        best_toml=paths.get("best"),
        report=paths["report"],
        summary=paths["summary"],
        tasks_computed=runner.computed,
    )


@dataclass(frozen=True)
class StudyPlan:
    """A checked study: what :func:`tune` would run and where, before anything is written."""

    env_id: str
    env_spec: Any
    space: SearchSpace
    settings: dict[str, Any]  # what the run folder records (a rerun must match it)
    tune_seeds: list[int]
    eval_seeds: list[int]
    trials: int
    out: Path
    study_name: str
    resumes: bool  # the folder holds a study with the same settings

    @property
    def max_tasks(self) -> int:
        """(trial, seed) tasks at most, held-out evaluation included (pruning runs fewer)."""
        return self.trials * len(self.tune_seeds) + 2 * len(self.eval_seeds)


def plan_study(
    env_id: str,
    approximator: str = "booster",
    exploration: str | None = "uniform",
    *,
    trials: int = 20,
    budget: int = 30_000,
    seeds: int = 3,
    metric: str = "greedy",
    preset: str = DEFAULT_PRESET,
    space: str | os.PathLike[str] | dict[str, Any] | None = None,
    eval_seeds: int | Sequence[int] = 10,
    tune_seeds: Sequence[int] | None = None,
    eval_episodes: int = 10,
    last_k: int = 10,
    out: str | os.PathLike[str] | None = None,
    study_name: str | None = None,
) -> StudyPlan:
    """Check :func:`tune`'s arguments (those it shares) and say what it would run.

    Every check :func:`tune` makes before its first trial: the counts, the metric, the seeds,
    the space, the env and components (one agent is built), and a folder's recorded settings.
    Nothing is written (``geql tune --dry-run``); the storage is not opened.
    """
    import_optuna()  # the tune extra: refused first, as the run would be
    _check_counts(trials=trials, budget=budget, eval_episodes=eval_episodes, last_k=last_k)
    if metric not in METRICS:
        raise ConfigError(f"unknown metric {metric!r}; choose one of {list(METRICS)}")
    tuning, held_out = check_seeds(seeds, tune_seeds, eval_seeds)
    entries = read_space_file(space) if isinstance(space, str | os.PathLike) else space
    where = f"--space {space}" if isinstance(space, str | os.PathLike) else "space"
    search_space = build_space(approximator, exploration, preset, entries, where)
    env_spec = _check_env(env_id, search_space)
    study_name = study_name or default_study_name(env_id, search_space)
    out = Path(out if out is not None else Path("results") / "tune" / study_name)
    settings = {
        "env_id": env_id,
        "approximator": approximator,
        "exploration": search_space.exploration,
        "preset": preset,
        "space": search_space.to_json(),
        "budget": budget,
        "metric": metric,
        "eval_episodes": eval_episodes,
        "last_k": last_k if metric == "last-k" else None,
        "tune_seeds": tuning,
        "eval_seeds": held_out,
        "study_name": study_name,
    }
    resumes = recorded_folder(out, settings) is not None
    return StudyPlan(
        env_id, env_spec, search_space, settings, tuning, held_out, trials, out, study_name,
        resumes,
    )  # fmt: skip


def check_seeds(
    seeds: int, tune_seeds: Sequence[int] | None, eval_seeds: int | Sequence[int]
) -> tuple[list[int], list[int]]:
    """The tuning and held-out seed lists; a one-line ConfigError if they overlap or are bad."""
    if tune_seeds is None:
        _check_counts(seeds=seeds)
        tuning = [TUNING_SEED_BASE + i for i in range(seeds)]
    else:
        tuning = _seed_list(tune_seeds, "tuning seeds")
    if is_count(eval_seeds):
        _check_counts(eval_seeds=eval_seeds)
        held_out = list(range(int(eval_seeds)))
    else:
        held_out = _seed_list(eval_seeds, "evaluation seeds")
    overlap = sorted(set(tuning) & set(held_out))
    if overlap:
        raise ConfigError(
            f"tuning seeds and evaluation seeds overlap on {overlap}: held-out seeds must be "
            "seeds the search never saw"
        )
    return tuning, held_out


def _seed_list(values: Any, what: str) -> list[int]:
    if isinstance(values, str) or not isinstance(values, Sequence) or not values:
        raise ConfigError(f"{what} must be a non-empty list of seeds, got {values!r}")
    found = []
    for value in values:
        if not is_count(value) or value > MAX_SEED:
            raise ConfigError(f"{what}: {value!r} is not a seed (a whole number >= 0)")
        found.append(int(value))
    if len(set(found)) != len(found):
        raise ConfigError(f"{what} repeat a seed: {found}")
    return found


def _check_counts(**counts: Any) -> None:
    for name, value in counts.items():
        if not is_count(value) or value < 1:
            raise ConfigError(f"{name} must be a whole number >= 1, got {value!r}")


def _check_env(env_id: str, space: SearchSpace) -> Any:
    """The env's spec, after building one agent on it (a bad env or component fails here)."""
    env = make_env(env_id)
    try:
        make_agent(
            env,
            space.approximator,
            space.exploration,
            seed=0,
            preset=space.preset,
            **space.fixed_overrides(),
        )
        return env.spec if isinstance(env.spec, gym.envs.registration.EnvSpec) else None
    finally:
        env.close()


def default_study_name(env_id: str, space: SearchSpace) -> str:
    """``CartPole-v1-booster-uniform``: the env and the components."""
    parts = [env_id.replace("/", "-"), space.approximator]
    if space.exploration is not None:
        parts.append(space.exploration)
    return "-".join(parts)


def _open_study(
    optuna: Any, out: Path, storage: str | None, name: str, seed: int, startup: int
) -> Any:
    if storage is None:
        from optuna.storages.journal import JournalFileBackend

        storage = optuna.storages.JournalStorage(JournalFileBackend(str(out / JOURNAL_FILE)))
    try:
        existing = len(optuna.load_study(study_name=name, storage=storage).trials)
    except KeyError:
        existing = 0
    except Exception as error:  # noqa: BLE001 - a bad URL, a missing driver: one line
        raise ConfigError(f"--storage {storage}: {error}") from None
    # A resumed study's sampler is seeded past the trials it has, so that its random start
    # does not propose the first run's points again.
    sampler = optuna.samplers.TPESampler(
        seed=seed + existing, multivariate=True, constant_liar=True
    )
    pruner = optuna.pruners.MedianPruner(n_startup_trials=startup, n_warmup_steps=0)
    return optuna.create_study(
        study_name=name,
        storage=storage,
        sampler=sampler,
        pruner=pruner,
        direction="maximize",
        load_if_exists=True,
    )


def _progress(total: int, done: int, enabled: bool | None) -> Any:
    from tqdm.auto import tqdm

    disable = None if enabled is None else not enabled
    return tqdm(total=total, initial=done, desc="trials", unit="trial", disable=disable)


def _evaluate_best(
    optuna: Any, study: Any, runner: Runner, space: SearchSpace, seeds: list[int]
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        return None, None
    trial = study.best_trial
    best = {"number": trial.number, "value": trial.value, "params": space.overrides(trial.params)}
    # The best may be the preset itself (the enqueued first trial): then the held-out seeds
    # are trained once, and the report says the search found nothing better.
    same = space.is_preset(best["params"])
    candidates = {"defaults": {}} if same else {"tuned": best["params"], "defaults": {}}
    values = evaluate(runner, candidates, seeds)
    evaluation: dict[str, Any] = {"seeds": seeds, "tuned_is_preset": same}
    for name in ("tuned", "defaults"):
        sample = values["defaults" if same else name]
        array = np.asarray(sample, dtype=np.float64)
        stderr = float(array.std(ddof=1) / np.sqrt(len(array))) if len(array) > 1 else None
        evaluation[name] = {"mean": float(array.mean()), "stderr": stderr, "values": sample}
    evaluation["welch"] = None
    if not same:
        comparison = welch_test(np.asarray(values["tuned"]), np.asarray(values["defaults"]))
        evaluation["welch"] = {"t": comparison.t, "p": comparison.p}
    return evaluation, best
