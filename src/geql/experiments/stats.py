"""Statistics of the figures and tables: running averages, standard-error bands, Welch tests.

Definitions (the report repeats them):

- **Running average** of a trial at episode ``t`` (1-based): the mean of that trial's returns over
  episodes ``1..t``. The curve of a config is the mean of its trials' running averages at each
  ``t``; the band is +-2 standard errors of that mean across trials (sample standard deviation
  with ``ddof=1`` over ``sqrt(trials)``).
- **Per-trial metrics**: ``run_mean`` is a trial's mean return over all episodes (its running
  average at the last episode); ``last_mean`` / ``first_mean`` are its mean over the last / first
  ``k`` episodes.
- **Tests**: Welch's t-test (``scipy.stats.ttest_ind(equal_var=False)``) between two configs'
  per-trial metrics; a paired t-test (``scipy.stats.ttest_rel``) for "learns" (last-k vs
  first-k of the same trials). When both samples have zero variance the t statistic is
  undefined; the p-value is then 0 if the means differ and 1 if they are equal.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


def running_average(returns: np.ndarray) -> np.ndarray:
    """Per-trial running average ``out[i, t] = mean(returns[i, :t + 1])`` of (trials, episodes)."""
    returns = np.asarray(returns, dtype=np.float64)
    if returns.ndim != 2:
        raise ValueError("running_average expects a (trials, episodes) array")
    return np.cumsum(returns, axis=1) / np.arange(1, returns.shape[1] + 1)


def mean_and_stderr(samples: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error (``ddof=1``; 0 for a single sample) along ``axis``."""
    samples = np.asarray(samples, dtype=np.float64)
    n = samples.shape[axis]
    mean = samples.mean(axis=axis)
    if n < 2:
        return mean, np.zeros_like(mean)
    return mean, samples.std(axis=axis, ddof=1) / math.sqrt(n)


@dataclass(frozen=True)
class TrialMetrics:
    """Per-trial scalar summaries of one config (each array has one entry per trial)."""

    run_mean: np.ndarray
    last_mean: np.ndarray
    first_mean: np.ndarray
    k: int
    returns: np.ndarray

    def metric(self, name: str) -> np.ndarray:
        """The per-trial metric called ``name`` (``run_mean``, ``last_mean``, ``first_mean``)."""
        return getattr(self, name)

    def block_mean(self, start: int) -> np.ndarray | None:
        """Per-trial mean of the ``k`` episodes from ``start`` on.

        ``None`` if that block would reach into the last ``k`` episodes (nothing to compare).
        """
        if start + 2 * self.k > self.returns.shape[1]:
            return None
        return self.returns[:, start : start + self.k].mean(axis=1)


def trial_metrics(returns: np.ndarray, k: int) -> TrialMetrics:
    """:class:`TrialMetrics` of a (trials, episodes) return matrix; ``k`` is capped at episodes."""
    returns = np.asarray(returns, dtype=np.float64)
    k = max(1, min(k, returns.shape[1]))
    return TrialMetrics(
        run_mean=returns.mean(axis=1),
        last_mean=returns[:, -k:].mean(axis=1),
        first_mean=returns[:, :k].mean(axis=1),
        k=k,
        returns=returns,
    )


@dataclass(frozen=True)
class Comparison:
    """A two-sample comparison: means, difference, t statistic and two-sided p-value."""

    a: str
    b: str
    mean_a: float
    mean_b: float
    t: float
    p: float

    @property
    def difference(self) -> float:
        return self.mean_a - self.mean_b


def _degenerate_p(a: np.ndarray, b: np.ndarray) -> float:
    return 0.0 if not np.isclose(a.mean(), b.mean()) else 1.0


def _scipy_test(name: str) -> Callable[..., Any]:
    """``scipy.stats.<name>``, imported on first use.

    scipy.stats is imported where a test runs, not with this module: the report, and so every
    ``geql`` command, imports this module, and only the claims need the tests.
    """
    from scipy import stats

    return getattr(stats, name)


def _quietly(test: Callable[..., Any], *samples: np.ndarray, **kwargs: Any) -> Any:
    """``test(*samples)`` without scipy's warning on samples that are nearly constant.

    (Trials that all end at the same policy give returns equal up to rounding; scipy warns that
    its moments lose precision there. The statistic is still what it is: a spread that small
    against the means makes a difference of the means decisive, or none.)
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        return test(*samples, **kwargs)


def welch_test(a: np.ndarray, b: np.ndarray, name_a: str = "a", name_b: str = "b") -> Comparison:
    """Welch's unequal-variance t-test of ``a`` against ``b`` (see the module docstring)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if len(a) < 2 or len(b) < 2:
        return Comparison(name_a, name_b, float(a.mean()), float(b.mean()), math.nan, math.nan)
    if a.var() == 0.0 and b.var() == 0.0:
        t, p = math.nan, _degenerate_p(a, b)
    else:
        result = _quietly(_scipy_test("ttest_ind"), a, b, equal_var=False)
        t, p = float(result.statistic), float(result.pvalue)
    return Comparison(name_a, name_b, float(a.mean()), float(b.mean()), t, p)


def paired_test(after: np.ndarray, before: np.ndarray, name: str = "") -> Comparison:
    """Paired t-test of ``after`` against ``before`` (same trials, e.g. last-k vs first-k)."""
    after = np.asarray(after, dtype=np.float64)
    before = np.asarray(before, dtype=np.float64)
    if len(after) < 2:
        return Comparison(name, name, float(after.mean()), float(before.mean()), math.nan, math.nan)
    diff = after - before
    if diff.var() == 0.0:
        t, p = math.nan, (0.0 if diff.mean() != 0.0 else 1.0)
    else:
        result = _quietly(_scipy_test("ttest_rel"), after, before)
        t, p = float(result.statistic), float(result.pvalue)
    return Comparison(name, name, float(after.mean()), float(before.mean()), t, p)


def pairwise_tests(samples: dict[str, np.ndarray]) -> list[Comparison]:
    """Welch tests between every pair of configs, in the order the configs are given."""
    return [
        welch_test(samples[a], samples[b], a, b)
        for a, b in itertools.combinations(list(samples), 2)
    ]


def step_profile(per_step: np.ndarray, blocks: int) -> list[tuple[int, int, np.ndarray]]:
    """Mean value relative to the episode's start, per step, for each block of episodes.

    ``per_step`` is a (trials, episodes) object array of per-step value arrays (reset first). The
    episodes split into ``blocks`` equal parts; for each it returns ``(first, last, profile)``
    with 1-based episode numbers and ``profile[t]`` the mean of ``v[t] - v[0]`` over the trials
    and the part's episodes that last at least ``t`` steps.
    """
    n_episodes = per_step.shape[1]
    edges = np.linspace(0, n_episodes, blocks + 1).round().astype(int)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if hi <= lo:
            continue
        series = [np.asarray(v, dtype=np.float64) for v in per_step[:, lo:hi].ravel()]
        series = [v - v[0] for v in series if len(v)]
        longest = max(len(v) for v in series)
        padded = np.full((len(series), longest), np.nan)
        for row, values in enumerate(series):
            padded[row, : len(values)] = values
        out.append((int(lo) + 1, int(hi), np.nanmean(padded, axis=0)))
    return out
