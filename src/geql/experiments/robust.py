"""Robust aggregate statistics for a report, computed with rliable (Agarwal et al., NeurIPS 2021).

"Deep RL at the edge of the statistical precipice" recommends, beside (or instead of) means and
t-tests over few trials: the interquartile mean (IQM, the mean of the middle 50% of trials) with
stratified bootstrap confidence intervals, the probability of improvement P(X > Y) between two
configs, and performance profiles (the share of trials scoring above each threshold). Every
report shows them (``docs/experiments.md`` says how to read them); the numbers come from
``rliable``, seeded from the spec's root seed, so a report is the same each time it is written.

With one task per report the stratified bootstrap resamples trials; the per-trial score is the
mean return over the run (and, for the IQM table, also over the last ``k`` episodes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geql.experiments.stats import TrialMetrics

# Bootstrap resamples per interval, and thresholds of the profile: rliable's bootstraps loop in
# Python (a Mann-Whitney test per resample for P(A > B), a vectorized call per threshold for the
# profile), so a report's cost grows with these; they are as small as intervals shown to two
# or three decimals allow.
REPS_IQM = 1000
REPS_IMPROVEMENT = 500
REPS_PROFILE = 300
PROFILE_POINTS = 26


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


def robust_stats(
    metrics: dict[str, TrialMetrics], pairs: list[tuple[str, str]], seed: int
) -> RobustStats | None:
    """IQMs, P(A > B) for ``pairs`` and performance profiles; None with fewer than 2 trials."""
    # rliable's bootstraps draw from NumPy's global generator (its random_state argument does
    # not reach them), so seed that one for the call and put it back afterwards.
    saved = np.random.get_state()
    np.random.seed(seed % 2**32)
    try:
        return _robust_stats(metrics, pairs)
    finally:
        np.random.set_state(saved)


def _robust_stats(
    metrics: dict[str, TrialMetrics], pairs: list[tuple[str, str]]
) -> RobustStats | None:
    from rliable import library as rly
    from rliable import metrics as rly_metrics

    usable = {name: m for name, m in metrics.items() if len(m.run_mean) >= 2}
    if not usable:
        return None

    def iqm(x: np.ndarray) -> np.ndarray:
        return np.array([rly_metrics.aggregate_iqm(x)])

    intervals = {}
    for key, column in (("run", "run_mean"), ("last", "last_mean")):
        scores = {name: _scores(m.metric(column)) for name, m in usable.items()}
        points, cis = rly.get_interval_estimates(scores, iqm, reps=REPS_IQM)
        intervals[key] = {
            name: Interval(float(points[name][0]), float(cis[name][0, 0]), float(cis[name][1, 0]))
            for name in scores
        }
    improvement = {}
    wanted = [(a, b) for a, b in pairs if a in usable and b in usable]
    if wanted:
        pair_scores = {
            f"{a},{b}": (_scores(usable[a].run_mean), _scores(usable[b].run_mean))
            for a, b in wanted
        }
        points, cis = rly.get_interval_estimates(
            pair_scores,
            rly_metrics.probability_of_improvement,
            reps=REPS_IMPROVEMENT,
        )
        for a, b in wanted:
            key = f"{a},{b}"
            improvement[(a, b)] = Interval(
                float(points[key]), float(cis[key][0, 0]), float(cis[key][1, 0])
            )
    everything = np.concatenate([m.run_mean for m in usable.values()])
    taus = np.linspace(everything.min(), everything.max(), PROFILE_POINTS)
    scores = {name: _scores(m.run_mean) for name, m in usable.items()}
    # create_performance_profile's bootstrap, with this module's numbers of resamples.
    fractions, cis = rly.get_interval_estimates(
        scores,
        lambda x: rly.score_distributions(x, taus),
        reps=REPS_PROFILE,
    )
    profiles = {name: (np.asarray(fractions[name]), np.asarray(cis[name])) for name in scores}
    return RobustStats(intervals["run"], intervals["last"], improvement, taus, profiles)


# The aggregates over games of normalised scores, in the report's column order.
AGGREGATES = ("IQM", "mean", "median")


def game_aggregates(scores: dict[str, np.ndarray], seed: int) -> dict[str, dict[str, Interval]]:
    """IQM, mean and median over games of ``scores`` (config -> (runs, games)), by rliable.

    The intervals are 95% stratified bootstrap intervals (runs resampled within each game);
    with one run per game they collapse to the point (nothing to resample).
    """
    from rliable import library as rly
    from rliable import metrics as rly_metrics

    def aggregate(x: np.ndarray) -> np.ndarray:
        return np.array(
            [
                rly_metrics.aggregate_iqm(x),
                rly_metrics.aggregate_mean(x),
                rly_metrics.aggregate_median(x),
            ]
        )

    out: dict[str, dict[str, Interval]] = {}
    saved = np.random.get_state()
    np.random.seed(seed % 2**32)
    try:
        for name, matrix in scores.items():
            points = aggregate(matrix)
            if len(matrix) < 2:
                cis = np.stack([points, points])
            else:
                _, intervals = rly.get_interval_estimates({name: matrix}, aggregate, reps=REPS_IQM)
                cis = intervals[name]
            out[name] = {
                what: Interval(float(points[i]), float(cis[0, i]), float(cis[1, i]))
                for i, what in enumerate(AGGREGATES)
            }
    finally:
        np.random.set_state(saved)
    return out
