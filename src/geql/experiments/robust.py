"""Robust aggregate statistics for a report, as rliable defines them (Agarwal et al., NeurIPS 2021).

"Deep RL at the edge of the statistical precipice" recommends, beside (or instead of) means and
t-tests over few trials: the interquartile mean (IQM, the mean of the middle 50% of trials) with
stratified bootstrap confidence intervals, the probability of improvement P(X > Y) between two
configs, and performance profiles (the share of trials scoring above each threshold). Every
report shows them (``docs/experiments.md`` says how to read them).

The point estimates are rliable's functions applied to the scores. The intervals are rliable's
method (the stratified bootstrap of ``rliable.library.get_interval_estimates``: each task's runs
resampled with replacement, each config of a pair independently, 95% percentile intervals), with
every resample drawn and scored at once in NumPy: rliable scores one resample per Python call
(a SciPy trimmed mean or Mann-Whitney test each), which made the bootstraps half the cost of the
quick reproduction. The resamples come from a generator seeded by the spec's root seed, so a
report is the same each time it is written.

With one task per report the stratified bootstrap resamples trials; the per-trial score is the
mean return over the run (and, for the IQM table, also over the last ``k`` episodes).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from geql.experiments.stats import TrialMetrics

# Bootstrap resamples per interval (rliable's own default for its profiles), and thresholds of
# the profile.
REPS = 2000
PROFILE_POINTS = 26
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """A point estimate and its 95% stratified bootstrap confidence interval."""

    value: float
    low: float
    high: float


@dataclass(frozen=True)
class RobustStats:
    """What the report's robust section shows; see the module docstring."""

    iqm_run: dict[str, Interval]
    iqm_last: dict[str, Interval]
    improvement: dict[tuple[str, str], Interval]
    taus: np.ndarray
    profiles: dict[str, tuple[np.ndarray, np.ndarray]]  # config -> (fraction, (2, n) CI)


def _scores(values: np.ndarray) -> np.ndarray:
    """Scores in the layout rliable takes: (runs, tasks), here one task."""
    return np.asarray(values, dtype=np.float64).reshape(-1, 1)


def bootstrap_interval(
    samples: tuple[np.ndarray, ...],
    statistic: Callable[..., np.ndarray],
    reps: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """The 95% stratified percentile bootstrap interval of ``statistic`` over ``samples``.

    Each sample is a ``(runs, tasks)`` matrix; every resample draws each task's runs with
    replacement, each sample independently (rliable's ``StratifiedBootstrap`` and
    ``StratifiedIndependentBootstrap``). ``statistic`` takes the resamples, each
    ``(reps, runs, tasks)``, and returns ``(reps, k)``; the result is ``(2, k)``: the lower
    bounds, then the upper ones (``np.percentile``'s linear interpolation, as rliable's).
    """
    resampled = []
    for x in samples:
        runs, tasks = x.shape
        rows = rng.integers(0, runs, size=(reps, runs, tasks))
        resampled.append(x[rows, np.arange(tasks)])
    values = statistic(*resampled)
    alpha = 100.0 * (1.0 - CONFIDENCE) / 2.0
    return np.percentile(values, [alpha, 100.0 - alpha], axis=0)


def _iqm(x: np.ndarray) -> np.ndarray:
    """The ``aggregate_iqm`` of rliable for every resample of ``x`` (``(reps, runs, tasks)``)."""
    flat = np.sort(x.reshape(len(x), -1), axis=1)
    cut = int(0.25 * flat.shape[1])  # scipy.stats.trim_mean's cut
    return flat[:, cut : flat.shape[1] - cut].mean(axis=1, keepdims=True)


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The ``probability_of_improvement`` of rliable for every pair of resamples.

    Per task, the Mann-Whitney U statistic of X over Y divided by the pairs (ties count half),
    then the mean over tasks.
    """
    greater = (x[:, :, None, :] > y[:, None, :, :]).mean(axis=(1, 2))
    equal = (x[:, :, None, :] == y[:, None, :, :]).mean(axis=(1, 2))
    return (greater + 0.5 * equal).mean(axis=1, keepdims=True)


def robust_stats(
    metrics: dict[str, TrialMetrics], pairs: list[tuple[str, str]], seed: int
) -> RobustStats | None:
    """IQMs, P(A > B) for ``pairs`` and performance profiles; None with fewer than 2 trials."""
    from rliable import library as rly
    from rliable import metrics as rly_metrics

    usable = {name: m for name, m in metrics.items() if len(m.run_mean) >= 2}
    if not usable:
        return None
    rng = np.random.default_rng(seed % 2**32)
    intervals = {}
    for key, column in (("run", "run_mean"), ("last", "last_mean")):
        intervals[key] = {}
        for name, m in usable.items():
            scores = _scores(m.metric(column))
            ci = bootstrap_interval((scores,), _iqm, REPS, rng)
            value = float(rly_metrics.aggregate_iqm(scores))
            intervals[key][name] = Interval(value, float(ci[0, 0]), float(ci[1, 0]))
    improvement = {}
    for a, b in pairs:
        if a in usable and b in usable:
            x, y = _scores(usable[a].run_mean), _scores(usable[b].run_mean)
            ci = bootstrap_interval((x, y), _improvement, REPS, rng)
            value = float(rly_metrics.probability_of_improvement(x, y))
            improvement[(a, b)] = Interval(value, float(ci[0, 0]), float(ci[1, 0]))
    everything = np.concatenate([m.run_mean for m in usable.values()])
    taus = np.linspace(everything.min(), everything.max(), PROFILE_POINTS)

    def profile(x: np.ndarray) -> np.ndarray:
        return (x.reshape(len(x), -1)[:, :, None] > taus).mean(axis=1)

    profiles = {}
    for name, m in usable.items():
        scores = _scores(m.run_mean)
        fraction = np.asarray(rly.score_distributions(scores, taus))
        profiles[name] = (fraction, bootstrap_interval((scores,), profile, REPS, rng))
    return RobustStats(intervals["run"], intervals["last"], improvement, taus, profiles)


# The aggregates over games of normalised scores, in the report's column order.
AGGREGATES = ("IQM", "mean", "median")


def game_aggregates(scores: dict[str, np.ndarray], seed: int) -> dict[str, dict[str, Interval]]:
    """IQM, mean and median over games of ``scores`` (config -> (runs, games)), as rliable's.

    The intervals are 95% stratified bootstrap intervals (runs resampled within each game);
    with one run per game they collapse to the point (nothing to resample).
    """
    from rliable import metrics as rly_metrics

    def aggregate(x: np.ndarray) -> np.ndarray:
        task_means = x.mean(axis=1)
        return np.column_stack(
            [_iqm(x)[:, 0], task_means.mean(axis=1), np.median(task_means, axis=1)]
        )

    rng = np.random.default_rng(seed % 2**32)
    out: dict[str, dict[str, Interval]] = {}
    for name, matrix in scores.items():
        points = np.array(
            [
                rly_metrics.aggregate_iqm(matrix),
                rly_metrics.aggregate_mean(matrix),
                rly_metrics.aggregate_median(matrix),
            ]
        )
        if len(matrix) < 2:
            cis = np.stack([points, points])
        else:
            cis = bootstrap_interval((np.asarray(matrix, dtype=np.float64),), aggregate, REPS, rng)
        out[name] = {
            what: Interval(float(points[i]), float(cis[0, i]), float(cis[1, i]))
            for i, what in enumerate(AGGREGATES)
        }
    return out
