"""What a report shows, computed from a loaded run: its tables as typed rows, before any text.

Every number the report prints is computed here (the figures draw the same curves): final
performance, the pairwise Welch tests, the claims, the greedy policies, the compute table, the
per-step profile and the robust statistics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geql.experiments.claims import ClaimResult, evaluate_claims
from geql.experiments.layout import CPU_TIME_COLUMN, GREEDY_COLUMN, MODEL_BYTES_COLUMN
from geql.experiments.report.load import ConfigResults, LoadedRun
from geql.experiments.report.steps import (
    games_of,
    normalised_scores,
    ragged_metrics,
    step_curve,
    step_grid,
)
from geql.experiments.robust import Interval, RobustStats, game_aggregates, robust_stats
from geql.experiments.stats import (
    Comparison,
    TrialMetrics,
    mean_and_stderr,
    pairwise_tests,
    running_average,
    step_profile,
    trial_metrics,
    welch_test,
)

Curve = tuple[np.ndarray, np.ndarray]  # mean and standard error per episode
StepProfile = list[tuple[int, int, np.ndarray]]  # (first episode, last episode, profile)


@dataclass(frozen=True)
class MeanAndError:
    """A mean over trials and its standard error."""

    mean: float
    stderr: float


@dataclass(frozen=True)
class FinalRow:
    """One config's final performance; ``None`` where it has no verified trial."""

    config: str
    trials: int
    whole_run: MeanAndError | None
    last_k: MeanAndError | None


@dataclass(frozen=True)
class WelchRow:
    """Two configs compared over the whole run and over the last k episodes."""

    whole_run: Comparison
    last_k: Comparison


@dataclass(frozen=True)
class GreedyRow:
    """One config's greedy policy after the run, beside the paper's number if it gives one."""

    config: str
    trials: int
    greedy: MeanAndError
    paper: float | None


@dataclass(frozen=True)
class ComputeRow:
    """One config's cost: wall and CPU seconds per trial, env steps per second, model size."""

    config: str
    trials: int
    seconds: MeanAndError
    cpu_seconds: MeanAndError | None  # None: not recorded for every trial
    steps_per_second: float
    model_megabytes: float | None  # None: not recorded


@dataclass(frozen=True)
class ReportData:
    """Everything the report's text and figures are made of."""

    present: dict[str, ConfigResults]
    metrics: dict[str, TrialMetrics]
    claims: list[ClaimResult]
    curves: dict[str, Curve]  # the running average of every config with trials
    final: list[FinalRow]
    welch: list[WelchRow]
    greedy: list[GreedyRow]
    compute: list[ComputeRow]
    clocks: dict[str, np.ndarray]  # mean cumulative training seconds per episode
    profiles: dict[str, StepProfile]  # the spec's per-step profile, per config that has it
    robust: RobustStats | None
    # A step budget: the env-step grid the curves and clocks are sampled on (None: episodes).
    grid: np.ndarray | None = None
    # A games axis with references: per config, normalised scores (runs, games) and their
    # aggregates over games (IQM, mean, median with 95% intervals).
    normalised: dict[str, np.ndarray] = field(default_factory=dict)
    aggregates: dict[str, dict[str, Interval]] = field(default_factory=dict)


def _mean_and_error(samples: np.ndarray) -> MeanAndError:
    """Over the first axis of ``samples``: per-trial values, or a (trials, 1) column of them."""
    mean, stderr = mean_and_stderr(samples)
    return MeanAndError(float(np.ravel(mean)[0]), float(np.ravel(stderr)[0]))


def _final_rows(run: LoadedRun, metrics: dict[str, TrialMetrics]) -> list[FinalRow]:
    rows = []
    for config in run.spec.configs:
        m = metrics.get(config.name)
        if m is None:
            rows.append(FinalRow(config.name, 0, None, None))
        else:
            whole, last = _mean_and_error(m.run_mean), _mean_and_error(m.last_mean)
            rows.append(FinalRow(config.name, len(m.run_mean), whole, last))
    return rows


def _welch_rows(metrics: dict[str, TrialMetrics]) -> list[WelchRow]:
    whole = pairwise_tests({n: m.run_mean for n, m in metrics.items()})
    return [
        WelchRow(test, welch_test(metrics[test.a].last_mean, metrics[test.b].last_mean))
        for test in whole
    ]


def _last_rows(result: ConfigResults, column: str) -> np.ndarray | None:
    """The last row of ``column`` in each trial (where the after-the-run values are kept)."""
    if column in result.ragged:
        return np.array([np.asarray(v, dtype=np.float64)[-1] for v in result.ragged[column]])
    if column in result.extras:
        return np.asarray(result.extras[column], dtype=np.float64)[:, -1]
    return None


def _greedy_rows(run: LoadedRun, present: dict[str, ConfigResults]) -> list[GreedyRow]:
    """Mean +- standard error over trials; empty unless the spec evaluates the greedy policy."""
    if not run.spec.greedy_episodes:
        return []
    rows = []
    for config in run.spec.configs:
        result = present.get(config.name)
        values = None if result is None else _last_rows(result, GREEDY_COLUMN)
        if values is None:
            continue
        greedy = _mean_and_error(values[:, None])
        paper = run.spec.paper_greedy.get(config.name)
        rows.append(GreedyRow(config.name, len(values), greedy, paper))
    return rows


def _ragged_compute_row(result: ConfigResults, model_size: bool) -> ComputeRow:
    """:func:`_compute_row` for trials of different episode counts (a step budget)."""
    columns = result.ragged
    wall = np.array([np.sum(w, dtype=np.float64) for w in columns["wall_time"]])
    steps = sum(float(np.sum(n)) for n in columns["length"])
    cpu_seconds = None
    if CPU_TIME_COLUMN in columns:
        per_trial = np.array([np.sum(c, dtype=np.float64) for c in columns[CPU_TIME_COLUMN]])
        if np.isfinite(per_trial).all():
            cpu_seconds = _mean_and_error(per_trial[:, None])
    size = _last_rows(result, MODEL_BYTES_COLUMN) if model_size else None
    return ComputeRow(
        result.name,
        len(wall),
        _mean_and_error(wall[:, None]),
        cpu_seconds,
        steps / max(float(wall.sum()), 1e-12),
        None if size is None else float(size.mean() / 1e6),
    )


def _compute_row(result: ConfigResults, model_size: bool) -> ComputeRow:
    if result.ragged:
        return _ragged_compute_row(result, model_size)
    wall = np.asarray(result.extras["wall_time"], dtype=np.float64)
    lengths = np.asarray(result.extras["length"], dtype=np.float64)
    cpu = result.extras.get(CPU_TIME_COLUMN)
    cpu_seconds = None
    if cpu is not None:
        per_trial = np.asarray(cpu, dtype=np.float64).sum(axis=1, keepdims=True)
        if np.isfinite(per_trial).all():
            cpu_seconds = _mean_and_error(per_trial)
    megabytes = None
    if model_size and MODEL_BYTES_COLUMN in result.extras:
        size = np.asarray(result.extras[MODEL_BYTES_COLUMN], dtype=np.float64)[:, -1]
        megabytes = float(size.mean() / 1e6)
    return ComputeRow(
        result.name,
        len(wall),
        _mean_and_error(wall.sum(axis=1, keepdims=True)),
        cpu_seconds,
        float(lengths.sum() / max(wall.sum(), 1e-12)),
        megabytes,
    )


def _clock(result: ConfigResults) -> np.ndarray:
    """The mean over trials of the training seconds spent by the end of each episode."""
    return np.asarray(result.extras["wall_time"], dtype=np.float64).cumsum(axis=1).mean(axis=0)


def _step_profiles(run: LoadedRun, present: dict[str, ConfigResults]) -> dict[str, StepProfile]:
    """The spec's per-step profile of each config it draws, where the trials hold the values."""
    profile = run.spec.profile
    if profile is None:
        return {}
    column = f"step_{profile.key}"
    return {
        name: step_profile(present[name].extras[column], profile.blocks)
        for name in profile.configs
        if name in present and column in present[name].extras
    }


def _claimed_pairs(claims: list[ClaimResult]) -> list[tuple[str, str]]:
    """The pairs the claims compare, each once, in the claims' order."""
    pairs: list[tuple[str, str]] = []
    for result in claims:
        for pair in result.claim.pairs:
            if tuple(pair) not in pairs:
                pairs.append(tuple(pair))
    return pairs


def compute(run: LoadedRun) -> ReportData:
    """The numbers of ``run``'s report."""
    spec = run.spec
    present = run.present()
    steps = run.manifest.steps
    if steps is None:
        metrics = {n: trial_metrics(r.returns, spec.last_k) for n, r in present.items()}
        curves = {n: mean_and_stderr(running_average(r.returns)) for n, r in present.items()}
        clocks = {n: _clock(r) for n, r in present.items()}
        grid = None
    else:
        metrics = {n: ragged_metrics(r.ragged["return"], spec.last_k) for n, r in present.items()}
        # To the last step any trial took: geql's agents end on the episode that reaches the
        # budget, so the last one ends past it (an episode still running at the budget counts).
        ends = [int(np.sum(n)) for r in present.values() for n in r.ragged["length"]]
        grid = step_grid(max([steps, *ends]))
        sampled = {n: step_curve(r, grid, spec.last_k) for n, r in present.items()}
        curves = {n: curve for n, (curve, _) in sampled.items()}
        clocks = {n: clock for n, (_, clock) in sampled.items()}
    claims = evaluate_claims(spec.claims, metrics)
    if spec.games:  # configs are compared within their game; across games, by aggregates
        groups = games_of(spec).values()
        welch = [row for names in groups for row in _welch_rows(_subset(metrics, names))]
        robust = None
    else:
        welch = _welch_rows(metrics)
        robust = robust_stats(metrics, _claimed_pairs(claims), spec.seed)
    normalised = normalised_scores(spec, metrics)
    return ReportData(
        present=present,
        metrics=metrics,
        claims=claims,
        curves=curves,
        final=_final_rows(run, metrics),
        welch=welch,
        greedy=_greedy_rows(run, present),
        compute=[_compute_row(r, spec.compute) for r in present.values()],
        clocks=clocks,
        profiles=_step_profiles(run, present),
        robust=robust,
        grid=grid,
        normalised=normalised,
        aggregates=game_aggregates(normalised, spec.seed) if normalised else {},
    )


def _subset(metrics: dict[str, TrialMetrics], names: list[str]) -> dict[str, TrialMetrics]:
    return {n: metrics[n] for n in names if n in metrics}
