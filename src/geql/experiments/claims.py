"""Check the paper's claims, written declaratively in a spec, against measured per-trial metrics."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from geql.experiments.specs import CONFIG_CLAIMS, ClaimSpec
from geql.experiments.stats import Comparison, TrialMetrics, paired_test, welch_test


@dataclass(frozen=True)
class ClaimResult:
    """A claim's verdict: ``holds`` is ``None`` when the data cannot decide (configs missing)."""

    claim: ClaimSpec
    holds: bool | None
    measured: str
    comparisons: tuple[Comparison, ...] = ()

    @property
    def verdict(self) -> str:
        return {True: "holds", False: "does not hold", None: "undecided"}[self.holds]


def _fmt(value: float) -> str:
    return "nan" if math.isnan(value) else f"{value:.3g}"


def evaluate_claim(claim: ClaimSpec, metrics: dict[str, TrialMetrics]) -> ClaimResult:
    """Test one claim; every pair (or config) it names must pass for it to hold."""
    names = claim.configs if claim.kind in CONFIG_CLAIMS else {n for p in claim.pairs for n in p}
    missing = sorted(n for n in names if n not in metrics or len(metrics[n].run_mean) < 2)
    if missing:
        return ClaimResult(claim, None, f"needs at least 2 trials of {', '.join(missing)}")
    parts, passes, comparisons = [], [], []
    if claim.kind == "learns":
        start = claim.from_episode
        for name in claim.configs:
            m = metrics[name]
            before = m.block_mean(start)
            if before is None:
                return ClaimResult(
                    claim, None, f"{name}: too few episodes after episode {start} for two blocks"
                )
            test = paired_test(m.last_mean, before, name)
            comparisons.append(test)
            passes.append(test.difference > 0 and test.p < claim.alpha)
            first = f"episodes {start + 1}-{start + m.k}" if start else f"first-{m.k}"
            parts.append(
                f"{name}: last-{m.k} {_fmt(test.mean_a)} vs {first} {_fmt(test.mean_b)} "
                f"(p={_fmt(test.p)})"
            )
    elif claim.kind == "positive":
        for name in claim.configs:
            values = metrics[name].metric(claim.metric)
            test = paired_test(values, np.zeros_like(values), name)  # one-sample, against 0
            comparisons.append(test)
            passes.append(test.mean_a > 0 and test.p < claim.alpha)
            parts.append(f"{name}: {claim.metric} {_fmt(test.mean_a)} (p={_fmt(test.p)})")
    else:
        for a, b in claim.pairs:
            test = welch_test(
                metrics[a].metric(claim.metric), metrics[b].metric(claim.metric), a, b
            )
            comparisons.append(test)
            if claim.kind == "greater":
                passes.append(test.difference > 0 and test.p < claim.alpha)
            else:  # no_difference
                passes.append(not test.p < claim.alpha)
            parts.append(f"{a} {_fmt(test.mean_a)} vs {b} {_fmt(test.mean_b)} (p={_fmt(test.p)})")
    if any(math.isnan(c.p) for c in comparisons):
        return ClaimResult(claim, None, "; ".join(parts), tuple(comparisons))
    return ClaimResult(claim, all(passes), "; ".join(parts), tuple(comparisons))


def evaluate_claims(
    claims: tuple[ClaimSpec, ...], metrics: dict[str, TrialMetrics]
) -> list[ClaimResult]:
    """Every claim of a spec, in order."""
    return [evaluate_claim(claim, metrics) for claim in claims]
