"""The report's numbers for step budgets and games axes: curves against env steps, per game.

A trial on a budget of env steps holds as many episodes as the steps took, so its trials are
not rows of one matrix. Its curve is sampled on a grid of env steps instead of episodes:

- **Running return at step s**: the mean return of the last ``last_k`` episodes the trial had
  finished by env step ``s`` (fewer at the start; none before its first episode ends). MinAtar's
  published curves are this with k = 100, so a spec that sets ``last_k = 100`` compares like
  with like; a cumulative average from step 0 would lag millions of steps behind the policy.
- **Wall clock at step s**: the training seconds the trial had spent by step ``s`` (linear
  between episode ends); the wall-clock figure plots the mean over trials of both.
- **Per-trial metrics**: ``run_mean`` is the mean return over all of a trial's episodes,
  ``last_mean`` over its last ``last_k``, as for episode budgets.

With a games axis, every statistic compares configs within a game; across games the report
aggregates each config's ``last_mean`` normalised by the game's reference return (see
:func:`normalised_scores`).
"""

from __future__ import annotations

import warnings

import numpy as np

from geql.experiments.report.load import ConfigResults
from geql.experiments.specs import ExperimentSpec
from geql.experiments.stats import TrialMetrics

# Points of the env-step grid the curves are sampled on: smooth at a figure's width.
GRID_POINTS = 200


def step_grid(steps: int, points: int = GRID_POINTS) -> np.ndarray:
    """``points`` env-step counts evenly spaced from ``steps / points`` to ``steps``."""
    points = max(1, min(points, steps))
    return np.unique(np.round(np.linspace(steps / points, steps, points)).astype(np.int64))


def ragged_metrics(returns: list[np.ndarray], k: int) -> TrialMetrics:
    """:class:`TrialMetrics` of trials with different episode counts.

    ``last_mean`` and ``first_mean`` of a trial with fewer than ``k`` episodes are over all of
    them. The metrics' ``k`` and ``returns`` (what the ``learns`` claims compare blocks of) are
    capped at the shortest trial: each trial's first episodes, as many as the shortest has.
    """
    arrays = [np.asarray(r, dtype=np.float64) for r in returns]
    shortest = min(len(r) for r in arrays)
    return TrialMetrics(
        run_mean=np.array([r.mean() for r in arrays]),
        last_mean=np.array([r[-k:].mean() for r in arrays]),
        first_mean=np.array([r[:k].mean() for r in arrays]),
        k=max(1, min(k, shortest)),
        returns=np.stack([r[:shortest] for r in arrays]),
    )


def _nan_mean_and_stderr(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over trials (axis 0) of the trials that have a value."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a grid point no trial has reached
        count = np.sum(np.isfinite(samples), axis=0)
        mean = np.nanmean(samples, axis=0)
        spread = np.nanstd(samples, axis=0, ddof=1) if len(samples) > 1 else np.zeros_like(mean)
        stderr = np.where(count > 1, spread / np.sqrt(np.maximum(count, 1)), 0.0)
    return mean, stderr


def running_return(
    returns: np.ndarray, lengths: np.ndarray, grid: np.ndarray, k: int
) -> np.ndarray:
    """One trial's mean return over its last ``k`` finished episodes at each step of ``grid``."""
    returns = np.asarray(returns, dtype=np.float64)
    ends = np.cumsum(np.asarray(lengths, dtype=np.int64))
    totals = np.concatenate([[0.0], np.cumsum(returns)])
    finished = np.searchsorted(ends, grid, side="right")
    first = np.maximum(finished - k, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = (totals[finished] - totals[first]) / (finished - first)
    return np.where(finished > 0, value, np.nan)


def wall_clock(lengths: np.ndarray, wall_times: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """One trial's training seconds spent by each step of ``grid``."""
    ends = np.concatenate([[0], np.cumsum(np.asarray(lengths, dtype=np.int64))])
    seconds = np.concatenate([[0.0], np.cumsum(np.asarray(wall_times, dtype=np.float64))])
    return np.interp(grid, ends, seconds)


def step_curve(
    result: ConfigResults, grid: np.ndarray, k: int
) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """A config's running return on ``grid`` (mean, standard error) and its mean wall clock."""
    pairs = zip(result.ragged["return"], result.ragged["length"], strict=True)
    values = np.stack([running_return(r, n, grid, k) for r, n in pairs])
    clocks = np.stack(
        [
            wall_clock(n, w, grid)
            for n, w in zip(result.ragged["length"], result.ragged["wall_time"], strict=True)
        ]
    )
    return _nan_mean_and_stderr(values), clocks.mean(axis=0)


def games_of(spec: ExperimentSpec) -> dict[str, list[str]]:
    """Each game's configs, in the spec's order (one entry, ``""``, without a games axis)."""
    groups: dict[str, list[str]] = {}
    for config in spec.configs:
        groups.setdefault(config.game or "", []).append(config.name)
    return groups


def normalised_scores(
    spec: ExperimentSpec, metrics: dict[str, TrialMetrics]
) -> dict[str, np.ndarray]:
    """Per config across games: its trials' ``last_mean`` / the game's reference, (runs, games).

    Configs are matched across games by name (``<game>.<config>``); a config counts only where
    every game has a reference and at least one trial of it, and each game contributes the
    same number of runs (the fewest any game has), as rliable's (runs, tasks) layout needs.
    """
    if not spec.games or any(g.reference is None for g in spec.games):
        return {}
    by_base: dict[str, dict[str, str]] = {}
    for config in spec.configs:
        by_base.setdefault(config.base_name(), {})[config.game or ""] = config.name
    scores = {}
    for base, per_game in by_base.items():
        names = [per_game.get(g.name) for g in spec.games]
        if any(n is None or n not in metrics for n in names):
            continue
        runs = min(len(metrics[n].last_mean) for n in names)  # type: ignore[index]
        columns = [
            metrics[n].last_mean[:runs] / float(g.reference)  # type: ignore[arg-type,index]
            for n, g in zip(names, spec.games, strict=True)
        ]
        scores[base] = np.stack(columns, axis=1)
    return scores
